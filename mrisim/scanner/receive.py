"""The receive chain of a run: coils, their combination and thermal noise, in one place.

:class:`ReceiveChain` is what the acquisition and the reconstruction need to
know about the receiver: how a spoke is recorded (the signal model alone for
the single uniform coil, every coil of a :class:`~mrisim.scanner.coils.CoilArray`
otherwise), how coil images are combined (:mod:`mrisim.recon.coil_combination`),
the coil noise correlation, and the seed of the thermal noise
(:mod:`mrisim.scanner.noise`). With one uniform coil and no noise (the default) every
path is the one mrisim had before coils: ``physics.signal`` and
``Reconstructor.reconstruct`` unchanged.

Shapes: k-space is ``(n_spokes, n_readout)`` with one coil and ``(n_coils,
n_spokes, n_readout)`` with a coil array (coil first).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.geometry.pose import Pose
from mrisim.recon.coil_combination import combine_coils, sense_weights
from mrisim.recon.nufft import Reconstructor
from mrisim.scanner.coils import CoilArray, birdcage_array
from mrisim.scanner.noise import (
    ThermalNoise,
    element_correlation,
    image_noise_std,
    sigma_for_snr,
    signal_mask,
)
from mrisim.scanner.spoke_physics import SpokePhysics
from mrisim.scenario import AcquisitionConfig

__all__ = ["ReceiveChain", "build_receive_chain"]


@dataclass(frozen=True)
class ReceiveChain:
    """Coils, combination and noise seed of a run.

    Attributes
    ----------
    coils : CoilArray or None
        None: one uniform coil.
    correlation : ndarray, shape (n_coils, n_coils)
        Noise correlation ``C`` of the channels (``[[1]]`` for one coil).
    combination : {"sense", "rss"}
        How coil images are combined (ignored with one coil).
    combination_weights : ndarray, shape (n_coils, n, n), or None
        SENSE weights of the reference maps (None with one coil).
    noise_entropy : int or None
        Seed of the thermal noise; None: no noise.
    noise_pairing : {"paired", "independent"}
        One realisation for every estimator, or one each.
    """

    coils: CoilArray | None = None
    correlation: NDArray[np.float64] | None = None
    combination: str = "sense"
    combination_weights: NDArray[np.complex128] | None = None
    noise_entropy: int | None = None
    noise_pairing: str = "paired"

    @property
    def n_coils(self) -> int:
        """Number of receive channels."""
        return 1 if self.coils is None else self.coils.n_coils

    def signal(
        self, physics: SpokePhysics, k_fov: ArrayLike, true_pose: Pose, estimated_pose: Pose
    ) -> NDArray[np.complex128]:
        """The recorded signal at ``k_fov`` (shape of ``k_fov[0]``; coil axis first with coils)."""
        if self.coils is None:
            return physics.signal(k_fov, true_pose, estimated_pose)
        return self.coils.signal(physics, k_fov, true_pose, estimated_pose)

    def coil_images(
        self, reconstructor: Reconstructor, kspace: ArrayLike, *, adjoint: bool = False
    ) -> NDArray[np.complex128]:
        """Every coil's image, (n_coils, n, n) (one coil: (1, n, n))."""
        k = np.asarray(kspace)
        stack = k[None] if self.coils is None else k
        make = reconstructor.adjoint_image if adjoint else reconstructor.reconstruct
        return np.stack([make(kc) for kc in stack])

    def reconstruct(self, reconstructor: Reconstructor, kspace: ArrayLike) -> NDArray:
        """The run's image: ``reconstructor.reconstruct`` itself with one coil, else combined."""
        if self.coils is None:
            return reconstructor.reconstruct(kspace)
        return self.combine(self.coil_images(reconstructor, kspace))

    def combine(self, coil_images: ArrayLike) -> NDArray:
        """Combine coil images (n_coils, n, n) with the chain's method."""
        images = np.asarray(coil_images)
        if self.coils is None:
            return images[0]
        return combine_coils(
            images,
            method=self.combination,
            weights=self.combination_weights,  # type: ignore[arg-type]
        )

    def reference_image(self, reconstructor: Reconstructor, kspace: ArrayLike) -> NDArray:
        """The SNR's reference image: each coil's adjoint, SENSE-combined.

        See :mod:`mrisim.scanner.noise`.
        """
        images = self.coil_images(reconstructor, kspace, adjoint=True)
        if self.coils is None:
            return images[0]
        return combine_coils(images, method="sense", weights=self.combination_weights)

    def unit_noise_std(self, reconstructor: Reconstructor) -> NDArray[np.float64]:
        """``sigma_img / sigma`` of the reference image.

        See :func:`mrisim.scanner.noise.image_noise_std`.
        """
        return image_noise_std(reconstructor.weights, self.combination_weights, self.correlation)

    def thermal_noise(self, sigma: float) -> ThermalNoise | None:
        """The run's noise at this ``sigma``; None without noise."""
        if self.noise_entropy is None or not sigma > 0:
            return None
        corr = np.eye(1) if self.correlation is None else self.correlation
        return ThermalNoise(sigma, corr, self.noise_entropy, self.noise_pairing)

    def noise_sigma(
        self,
        acquisition: AcquisitionConfig,
        reconstructor: Reconstructor,
        gold_kspace: ArrayLike,
        rendered_phantom: ArrayLike,
    ) -> float:
        """``noise_sigma`` as given, or the one that gives the reference image ``snr``."""
        if acquisition.snr is None:
            return float(acquisition.noise_sigma or 0.0)
        return sigma_for_snr(
            acquisition.snr,
            self.reference_image(reconstructor, gold_kspace),
            signal_mask(rendered_phantom),
            self.unit_noise_std(reconstructor),
        )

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
    acquisition: AcquisitionConfig,
    *,
    combination: str,
    n: int,
    fov_mm: float,
    rng: np.random.Generator,
) -> ReceiveChain:
    """The chain a scenario asks for; draws the noise seed from ``rng`` only when there is noise.

    Parameters
    ----------
    acquisition : AcquisitionConfig
        ``coils``, ``noise_sigma`` / ``snr`` and ``noise_pairing``.
    combination : {"sense", "rss"}
        ``recon.coil_combination``.
    n, fov_mm : int, float
        The image grid of the reference maps.
    rng : numpy.random.Generator
        The run's Generator (one integer is drawn when there is noise).
    """
    entropy = int(rng.integers(2**63)) if acquisition.has_noise else None
    cfg = acquisition.coils
    if cfg is None or cfg.model == "uniform":
        return ReceiveChain(
            correlation=np.eye(1), noise_entropy=entropy, noise_pairing=acquisition.noise_pairing
        )
    coils = birdcage_array(
        count=cfg.count,
        radius_mm=cfg.radius_mm,
        fit_radius_mm=cfg.fit_radius_mm,
        harmonics=cfg.harmonics,
        period_mm=cfg.period_mm,
        angle_offset_rad=math.radians(cfg.angle_offset_deg),
    )
    correlation = element_correlation(coils.positions_mm, cfg.noise_correlation)
    return ReceiveChain(
        coils=coils,
        correlation=correlation,
        combination=combination,
        combination_weights=sense_weights(coils.maps(n, fov_mm), correlation),
        noise_entropy=entropy,
        noise_pairing=acquisition.noise_pairing,
    )
