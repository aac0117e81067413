"""The scanner: trajectory, spoke physics, receive chain and spoke times, and how a scan is
recorded.

:meth:`Scanner.record` is the prospective loop, the one way spokes are
recorded for an estimator: for each spoke, in time order, the estimator's
pose for the spoke's time (:class:`~mrisim.scanner.prospective.ProspectiveScan`,
fed by :mod:`mrisim.estimators.feed`) updates the FOV, and the spoke is
recorded from the signal model (:mod:`mrisim.scanner.spoke_physics`) under
the residual motion (``docs/conventions.md``), through every receive coil
when there are several (:mod:`mrisim.scanner.receive`). The estimators see
only tracker samples, never the recorded data, so the loop asks for every
spoke's pose first and then records the spokes in batches
(:meth:`~mrisim.scanner.receive.ReceiveChain.signal_spokes`), bit for bit
what recording them one by one gives. The whole scan and
the spokes reacquired after it (:mod:`mrisim.run.hybrid`) both go through it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from tqdm import tqdm

from mrisim.estimators.contract import Estimator
from mrisim.geometry.pose import Pose
from mrisim.scanner.coils import CoilArray
from mrisim.scanner.prospective import AcquisitionResult, ProspectiveScan
from mrisim.scanner.receive import ReceiveChain
from mrisim.scanner.spoke_physics import SpokePhysics
from mrisim.scanner.trajectory import RadialTrajectory
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["Scanner", "acquire"]


@dataclass(frozen=True, eq=False)
class Scanner:
    """What records the spokes of a run.

    Attributes
    ----------
    physics : SpokePhysics
        The signal model: the object and how a spoke sees it.
    kx, ky : ndarray, shape (n_spokes, n_readout)
        Nominal spokes in acquisition order (cycles/mm).
    spoke_times_s : ndarray, shape (n_spokes,)
        Time of each spoke (s).
    receive : ReceiveChain
        Coils and thermal noise; by default one uniform coil.
    tr_s : float or None
        Time between spokes (s): spokes recorded after the scan are this far apart.
    trajectory : RadialTrajectory or None
        The trajectory ``kx``, ``ky`` are the nominal spokes of, where there is one.
    """

    physics: SpokePhysics
    kx: NDArray[np.float64]
    ky: NDArray[np.float64]
    spoke_times_s: NDArray[np.float64]
    receive: ReceiveChain = field(default_factory=ReceiveChain)
    tr_s: float | None = None
    trajectory: RadialTrajectory | None = None

    @classmethod
    def radial(
        cls,
        trajectory: RadialTrajectory,
        physics: SpokePhysics,
        *,
        tr_ms: float,
        receive: ReceiveChain,
    ) -> Scanner:
        """A scanner of ``trajectory``'s spokes, one every ``tr_ms``, the first at t = 0."""
        kx, ky = trajectory.kspace_nominal()
        spoke_times_s = np.arange(trajectory.n_spokes) * tr_ms / 1e3
        return cls(physics, kx, ky, spoke_times_s, receive, tr_ms / 1e3, trajectory)

    @property
    def n_spokes(self) -> int:
        """Number of spokes of the scan."""
        return int(self.kx.shape[0])

    def motion_free(self) -> NDArray[np.complex128]:
        """Every spoke with zero residual motion: the gold standard.

        Recorded as :meth:`record` records, in the same batches of spokes, so
        that it is the oracle's acquisition bit for bit also where the
        object's transform of a batch depends on the batch (a NUFFT over the
        voxel phantom's voxels is exact only to its tolerance).
        """
        k = np.stack([self.kx, self.ky])
        poses = [Pose.identity()] * self.n_spokes
        return self.receive.signal_spokes(self.physics, k, poses, poses)

    def record(
        self,
        scan: ProspectiveScan,
        true_rotations: ArrayLike,
        true_translations_mm: ArrayLike,
        *,
        spokes: ArrayLike | None = None,
        times_s: ArrayLike | None = None,
    ) -> AcquisitionResult:
        """Record spokes for ``scan``'s estimator, in order, with the prospective loop.

        Parameters
        ----------
        scan : ProspectiveScan
            The estimator's scan; times must not be before its last recorded spoke's.
        true_rotations, true_translations_mm : array_like
            Ground truth at the spoke times, (n, 3, 3) and (n, 3).
        spokes : array_like of int, optional
            Which nominal spokes to record (default all, in acquisition order).
        times_s : array_like, shape (n,), optional
            Their times (s); default :attr:`spoke_times_s` (required with ``spokes``).

        Returns
        -------
        AcquisitionResult
            k-space (n, n_readout), or (n_coils, n, n_readout) with coils.

        Raises
        ------
        EstimatorFailed
            The estimator raised or returned an invalid pose; the message names
            it and the spoke.
        """
        if spokes is None:
            kx_nom, ky_nom = self.kx, self.ky
            times = self.spoke_times_s if times_s is None else np.asarray(times_s)
        else:
            if times_s is None:
                raise ValueError("spokes recorded out of the scan's order need their times_s")
            index = np.asarray(spokes)
            kx_nom, ky_nom, times = self.kx[index], self.ky[index], np.asarray(times_s)
        rotations = np.asarray(true_rotations)
        translations_mm = np.asarray(true_translations_mm)
        n_spokes = kx_nom.shape[0]
        poses_hat, step_ms = self._applied_poses(scan, times)
        rot_hat = np.array([p.rotation for p in poses_hat]).reshape(n_spokes, 3, 3)
        d_hat = np.array([p.translation_mm for p in poses_hat]).reshape(n_spokes, 3)
        true_poses = [Pose(rotations[s], translations_mm[s]) for s in range(n_spokes)]
        k = np.stack([kx_nom, ky_nom])
        kspace = self.receive.signal_spokes(self.physics, k, true_poses, poses_hat)
        return AcquisitionResult(scan.label, kspace, rot_hat, d_hat, step_ms)

    @staticmethod
    def _applied_poses(
        scan: ProspectiveScan, times_s: NDArray[np.float64]
    ) -> tuple[list[Pose], NDArray[np.float64]]:
        """The loop that must be sequential: the estimator's pose for each spoke, in time order,
        and the wall time of each step (ms)."""
        poses: list[Pose] = []
        step_ms = np.empty(len(times_s))
        bar = tqdm(
            range(len(times_s)),
            desc=scan.label,
            unit="spoke",
            disable=not scan.progress,
            leave=False,
        )
        for s in bar:
            pose_hat, step_ms[s] = scan.next_pose(float(times_s[s]))
            poses.append(pose_hat)
        return poses, step_ms


def acquire(
    physics: SpokePhysics,
    kx_nom: NDArray[np.float64],
    ky_nom: NDArray[np.float64],
    spoke_times_s: NDArray[np.float64],
    true_rotations: NDArray[np.float64],
    true_translations_mm: NDArray[np.float64],
    estimator: Estimator,
    setup: TrackerSetup,
    samples: Sequence[TrackerSample],
    *,
    label: str,
    coils: CoilArray | None = None,
    progress: bool = False,
) -> AcquisitionResult:
    """Run the prospective loop for one estimator (:meth:`Scanner.record` of these spokes).

    Parameters
    ----------
    physics : SpokePhysics
        The signal model (:mod:`mrisim.scanner.spoke_physics`): the object and how a spoke sees it.
    kx_nom, ky_nom : ndarray, shape (n_spokes, n_readout)
        Nominal spokes in acquisition order (cycles/mm).
    spoke_times_s : ndarray, shape (n_spokes,)
        Time of each spoke (s).
    true_rotations, true_translations_mm : ndarray
        Ground truth at the spoke times, (n_spokes, 3, 3) and (n_spokes, 3).
    estimator : Estimator
        Reset here with ``setup``; fed only the samples whose arrival time is
        not after the spoke's time, each once, in time order.
    setup : TrackerSetup
        Reference geometry, noise and timing.
    samples : sequence of TrackerSample
        All tracker samples, in time order.
    label : str
        Name for the results and the progress bar.
    coils : CoilArray, optional
        Receive coils fixed in the scanner frame; default one uniform coil.
    progress : bool
        Show a progress bar.

    Returns
    -------
    AcquisitionResult

    Raises
    ------
    EstimatorFailed
        The estimator raised (in ``reset``, ``update`` or ``predict``) or
        returned an invalid pose; the message names it and the spoke.
    """
    scanner = Scanner(physics, kx_nom, ky_nom, spoke_times_s, ReceiveChain(coils=coils))
    scan = ProspectiveScan(estimator, setup, samples, label=label, progress=progress)
    return scanner.record(scan, true_rotations, true_translations_mm)
