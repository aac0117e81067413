"""The receive side of the scanner: coils and thermal noise, in one place.

:class:`ReceiveChain` is what the acquisition needs to know about the
receiver: how a spoke is recorded (the signal model alone for the single
uniform coil, every coil of a :class:`~mrisim.scanner.coils.CoilArray`
otherwise), the coil noise correlation and the seed of the thermal noise
(:mod:`mrisim.scanner.noise`). How the coil images are combined is the
reconstruction's side (:class:`mrisim.recon.coil_combination.CoilCombiner`).
With one uniform coil and no noise (the default) the recorded signal is
``physics.signal`` itself.

Shapes: k-space is ``(n_spokes, n_readout)`` with one coil and ``(n_coils,
n_spokes, n_readout)`` with a coil array (coil first).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.geometry.pose import Pose
from mrisim.scanner.coils import CoilArray
from mrisim.scanner.noise import ThermalNoise, element_correlation
from mrisim.scanner.spoke_physics import SpokePhysics

__all__ = ["ReceiveChain", "build_receive_chain", "POINTS_PER_BATCH"]

#: Most k-space points (the coils' shifted points counted) handed to the signal model per batch
#: of spokes: large enough that the per-call cost vanishes, small enough to stay in the caches.
POINTS_PER_BATCH = 1 << 17


@dataclass(frozen=True)
class ReceiveChain:
    """Coils and noise seed of a run.

    Attributes
    ----------
    coils : CoilArray or None
        None: one uniform coil.
    correlation : ndarray, shape (n_coils, n_coils)
        Noise correlation ``C`` of the channels (``[[1]]`` for one coil).
    noise_entropy : int or None
        Seed of the thermal noise; None: no noise.
    noise_pairing : {"paired", "independent"}
        One realisation for every estimator, or one each.
    """

    coils: CoilArray | None = None
    correlation: NDArray[np.float64] | None = None
    noise_entropy: int | None = None
    noise_pairing: str = "paired"

    @property
    def n_coils(self) -> int:
        """Number of receive channels."""
        return 1 if self.coils is None else self.coils.n_coils

    def signal(
        self, physics: SpokePhysics, k_fov: ArrayLike, true_pose: Pose, estimated_pose: Pose
    ) -> NDArray[np.complex128]:
        """The recorded signal at ``k_fov`` (shape of ``k_fov[0]``; coil axis first with coils).

        The one place where one coil and a coil array part ways in the acquisition.
        """
        if self.coils is None:
            return physics.signal(k_fov, true_pose, estimated_pose)
        return self.coils.signal(physics, k_fov, true_pose, estimated_pose)

    def signal_spokes(
        self,
        physics: SpokePhysics,
        k_fov: ArrayLike,
        true_poses: Sequence[Pose],
        estimated_poses: Sequence[Pose],
    ) -> NDArray[np.complex128]:
        """The recorded spokes of ``k_fov`` (2, n_spokes, n_readout), each at its own poses:
        shape ``(n_spokes, n_readout)``, coil axis first with coils.

        Bit for bit :meth:`signal` spoke by spoke, in batches of spokes of at
        most ``POINTS_PER_BATCH`` points handed to the signal model (the
        coils' shifted points counted; at least one spoke). That holds for the
        analytic phantoms, evaluated point by point; the voxel phantom's NUFFT
        depends on the points it is handed to within its tolerance (1e-7
        relative), which is why the gold standard is recorded in these same
        batches (:meth:`mrisim.scanner.scanner.Scanner.motion_free`).
        """
        k = np.asarray(k_fov, dtype=np.float64)
        n_spokes = k.shape[1]
        per_spoke = int(np.prod(k.shape[2:], dtype=np.int64))
        if self.coils is not None:
            per_spoke *= self.coils.frequencies_per_mm.shape[0]
        batch = max(1, POINTS_PER_BATCH // max(per_spoke, 1))
        lead = () if self.coils is None else (self.coils.n_coils,)
        out = np.empty((*lead, *k.shape[1:]), dtype=np.complex128)
        for a in range(0, n_spokes, batch):
            part = slice(a, min(a + batch, n_spokes))
            trues, ests = true_poses[part], estimated_poses[part]
            if self.coils is None:
                out[part] = physics.signal_spokes(k[:, part], trues, ests)
            else:
                out[:, part] = self.coils.signal_spokes(physics, k[:, part], trues, ests)
        return out

    def thermal_noise(self, sigma: float) -> ThermalNoise | None:
        """The run's noise at this ``sigma``; None without noise."""
        if self.noise_entropy is None or not sigma > 0:
            return None
        corr = np.eye(1) if self.correlation is None else self.correlation
        return ThermalNoise(sigma, corr, self.noise_entropy, self.noise_pairing)

    def add_noise(
        self,
        kspace: ArrayLike,
        noise: ThermalNoise | None,
        index: int,
        *,
        stream: int = 0,
        n_slots: int | None = None,
    ) -> NDArray[np.complex128]:
        """``kspace`` plus realisation ``index`` of ``noise`` (the input itself without noise).

        ``n_slots``: draw the noise of that many spokes and use the first
        ``kspace``'s spoke count of them, so that spoke slot ``i`` gets the same
        noise however many spokes are recorded (the reacquired spokes).
        """
        k = np.asarray(kspace)
        if noise is None:
            return k
        per_coil = k.shape if self.coils is None else k.shape[1:]
        drawn = per_coil if n_slots is None else (int(n_slots), *per_coil[1:])
        n = noise.realisation(index, drawn, stream=stream)[:, : per_coil[0]]
        return k + (n[0] if self.coils is None else n)


def build_receive_chain(
    coils: CoilArray | None,
    *,
    noise_correlation: float,
    has_noise: bool,
    noise_pairing: str,
    rng: np.random.Generator,
) -> ReceiveChain:
    """A receive chain; draws the noise seed from ``rng`` only when there is noise.

    Parameters
    ----------
    coils : CoilArray or None
        The coil array; None: one uniform coil.
    noise_correlation : float
        Noise correlation of adjacent elements (:func:`~mrisim.scanner.noise.element_correlation`).
    has_noise : bool
        Whether thermal noise is added (its sigma is set later, by the run).
    noise_pairing : {"paired", "independent"}
        One realisation for every estimator, or one each.
    rng : numpy.random.Generator
        The run's Generator (one integer is drawn when there is noise).
    """
    entropy = int(rng.integers(2**63)) if has_noise else None
    if coils is None:
        return ReceiveChain(
            correlation=np.eye(1), noise_entropy=entropy, noise_pairing=noise_pairing
        )
    return ReceiveChain(
        coils=coils,
        correlation=element_correlation(coils.positions_mm, noise_correlation),
        noise_entropy=entropy,
        noise_pairing=noise_pairing,
    )
