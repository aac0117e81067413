"""The per-spoke prospective-correction loop.

For each spoke, in acquisition order, the loop hands the estimator every
tracker sample that has arrived by the spoke's time (:mod:`mrisim.estimators.feed`), asks
it for the pose it expects then, updates the FOV with that pose and records
the spoke from the signal model (:mod:`mrisim.scanner.spoke_physics`) under the residual
motion (``docs/conventions.md``), through every receive coil when there are
several (:mod:`mrisim.scanner.coils`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from mrisim.estimators.contract import Estimator, check_pose
from mrisim.estimators.feed import SampleFeed
from mrisim.geometry.pose import Pose
from mrisim.scanner.coils import CoilArray
from mrisim.scanner.spoke_physics import SpokePhysics
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = [
    "AcquisitionResult",
    "EstimatorFailed",
    "ProspectiveScan",
    "acquire",
]


class EstimatorFailed(RuntimeError):
    """An estimator raised, or returned an invalid pose, during the acquisition.

    Attributes
    ----------
    label : str
        The estimator's name in the results.
    spoke : int or None
        The spoke at which it failed (None: in ``reset``).
    message : str
        One line: ``estimator 'NAME' failed at spoke S: ValueError: ...``.
    """

    def __init__(self, label: str, spoke: int | None, cause: BaseException) -> None:
        where = "in reset" if spoke is None else f"at spoke {spoke}"
        detail = str(cause).splitlines()[0] if str(cause) else ""
        self.label, self.spoke = label, spoke
        self.message = f"estimator {label!r} failed {where}: {type(cause).__name__}: {detail}"
        super().__init__(self.message)


@dataclass(frozen=True)
class AcquisitionResult:
    """One estimator's acquisition.

    Attributes
    ----------
    label : str
        The estimator's name in the results.
    kspace : ndarray, shape (n_spokes, n_readout), complex
        Recorded spokes at their nominal coordinates; (n_coils, n_spokes,
        n_readout) with a coil array.
    rotation_hat : ndarray, shape (n_spokes, 3, 3)
        Pose the FOV was updated with, per spoke.
    translation_hat_mm : ndarray, shape (n_spokes, 3)
        Translation the FOV was updated with, per spoke (mm).
    step_ms : ndarray, shape (n_spokes,)
        Wall time of the estimator's ``update`` calls and its ``predict`` for
        that spoke (ms).
    """

    label: str
    kspace: NDArray[np.complex128]
    rotation_hat: NDArray[np.float64]
    translation_hat_mm: NDArray[np.float64]
    step_ms: NDArray[np.float64]


class ProspectiveScan:
    """A scan in progress: one estimator, fed by the feeding rule, spokes recorded in time order.

    :func:`acquire` records a whole acquisition with one; a scan that goes on
    after its last spoke (spokes reacquired at the end,
    :mod:`mrisim.run.hybrid`) calls :meth:`record` again with later times,
    and the estimator carries on from where it was.

    Parameters
    ----------
    physics : SpokePhysics
        The signal model (:mod:`mrisim.scanner.spoke_physics`): the object and how a spoke sees it.
    estimator : Estimator
        Reset here with ``setup``.
    setup : TrackerSetup
        Reference geometry, noise and timing.
    samples : sequence of TrackerSample
        All tracker samples, in time order; each reaches the estimator once it
        has arrived.
    label : str
        Name for the results and the progress bar.
    coils : CoilArray, optional
        Receive coils fixed in the scanner frame (:mod:`mrisim.scanner.coils`); by
        default one uniform coil, the signal model itself.
    progress : bool
        Show a progress bar.
    """

    def __init__(
        self,
        physics: SpokePhysics,
        estimator: Estimator,
        setup: TrackerSetup,
        samples: Sequence[TrackerSample],
        *,
        label: str,
        coils: CoilArray | None = None,
        progress: bool = False,
    ) -> None:
        self.physics = physics
        self.label = label
        self.coils = coils
        self.progress = progress
        try:
            self._feed = SampleFeed(estimator, setup, samples)
        except Exception as exc:  # the estimator's own code: it costs only this estimator
            raise EstimatorFailed(label, None, exc) from exc
        self._n_recorded = 0

    def record(
        self,
        kx_nom: NDArray[np.float64],
        ky_nom: NDArray[np.float64],
        spoke_times_s: NDArray[np.float64],
        true_rotations: NDArray[np.float64],
        true_translations_mm: NDArray[np.float64],
    ) -> AcquisitionResult:
        """Record spokes in order (times not before the last recorded spoke's).

        Parameters
        ----------
        kx_nom, ky_nom : ndarray, shape (n_spokes, n_readout)
            Nominal spokes in acquisition order (cycles/mm).
        spoke_times_s : ndarray, shape (n_spokes,)
            Time of each spoke (s).
        true_rotations, true_translations_mm : ndarray
            Ground truth at the spoke times, (n_spokes, 3, 3) and (n_spokes, 3).

        Returns
        -------
        AcquisitionResult
            k-space (n_spokes, n_readout), or (n_coils, n_spokes, n_readout) with coils.

        Raises
        ------
        EstimatorFailed
            The estimator raised or returned an invalid pose; the message names
            it and the spoke.
        """
        n_spokes = kx_nom.shape[0]
        lead = () if self.coils is None else (self.coils.n_coils,)
        kspace = np.empty((*lead, *kx_nom.shape), dtype=np.complex128)
        rot_hat = np.empty((n_spokes, 3, 3))
        d_hat = np.empty((n_spokes, 3))
        step_ms = np.empty(n_spokes)
        spokes = tqdm(
            range(n_spokes), desc=self.label, unit="spoke", disable=not self.progress, leave=False
        )
        for s in spokes:
            spoke = self._n_recorded + s
            try:
                pose_hat, step_ms[s] = self._feed.step(float(spoke_times_s[s]))
                check_pose(pose_hat, self.label, spoke)
            except Exception as exc:  # the estimator's own code: it costs only this estimator
                raise EstimatorFailed(self.label, spoke, exc) from exc
            rot_hat[s] = pose_hat.rotation
            d_hat[s] = pose_hat.translation_mm
            true_pose = Pose(true_rotations[s], true_translations_mm[s])
            k = np.stack([kx_nom[s], ky_nom[s]])
            if self.coils is None:
                kspace[s] = self.physics.signal(k, true_pose, pose_hat)
            else:
                kspace[:, s] = self.coils.signal(self.physics, k, true_pose, pose_hat)
        self._n_recorded += n_spokes
        return AcquisitionResult(self.label, kspace, rot_hat, d_hat, step_ms)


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
    """Run the prospective loop for one estimator.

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
    scan = ProspectiveScan(
        physics, estimator, setup, samples, label=label, coils=coils, progress=progress
    )
    return scan.record(kx_nom, ky_nom, spoke_times_s, true_rotations, true_translations_mm)
