"""Coil combination: one image from the images of every coil.

- ``sense``: SENSE at full sampling (Roemer's optimal combination) with the
  reference maps ``s`` and the noise correlation ``C``::

      x(r) = s(r)^H C^-1 x_c(r) / (s(r)^H C^-1 s(r)),

  which returns the object itself (complex, its intensity units) where the
  maps are right, and has the least noise of any unbiased linear combination.
  The maps are the coils' sensitivities at the reference pose, as a
  calibration scan before the motion would measure them: a head that moves
  through the coils makes them wrong, which no correction of the FOV undoes.
- ``rss``: the root sum of squares ``sqrt(sum_c |x_c|^2)``, magnitude only,
  weighted by the coils' combined sensitivity ``sqrt(sum_c |s_c|^2)``; it needs
  no maps.

Both are per pixel; with one coil and no maps, ``sense`` returns the image
unchanged. With the iterative reconstruction (``method: cg``) and ``sense``,
the combiner solves for one image from every coil's k-space instead (CG-SENSE,
:meth:`mrisim.recon.nufft.Reconstructor.reconstruct_sense`), started from the
SENSE-combined adjoint images; ``rss`` combines each coil's own CG image.

:class:`CoilCombiner` is the reconstruction's side of a run's receive chain
(:class:`mrisim.scanner.receive.ReceiveChain`): every coil's image, their
combination, and the SNR's reference image. With one uniform coil its image
is ``Reconstructor.reconstruct`` itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.recon.nufft import Reconstructor
from mrisim.scanner.noise import image_noise_std, sigma_for_snr, signal_mask
from mrisim.scanner.receive import ReceiveChain

__all__ = ["CombinationMethod", "CoilCombiner", "combine_coils", "sense_weights"]

CombinationMethod = Literal["sense", "rss"]


def sense_weights(maps: ArrayLike, correlation: ArrayLike | None = None) -> NDArray[np.complex128]:
    """``u(r) = C^-1 s(r) / (s^H C^-1 s)``, (n_coils, ...): ``x = sum_c conj(u_c) x_c``."""
    s = np.asarray(maps, dtype=np.complex128)
    c = np.eye(s.shape[0]) if correlation is None else np.asarray(correlation, np.float64)
    cinv_s = np.tensordot(np.linalg.inv(c), s, axes=(1, 0))
    gain = np.real(np.sum(np.conj(s) * cinv_s, axis=0))
    return cinv_s / gain[None]


def combine_coils(
    coil_images: ArrayLike,
    *,
    method: CombinationMethod = "sense",
    weights: ArrayLike | None = None,
) -> NDArray:
    """One image from coil images (n_coils, n, n).

    Parameters
    ----------
    coil_images : array_like, shape (n_coils, n, n)
        Each coil's reconstruction.
    method : {"sense", "rss"}
        See the module docstring.
    weights : array_like, shape (n_coils, n, n), optional
        :func:`sense_weights` (required by ``sense``).

    Returns
    -------
    ndarray, shape (n, n)
        Complex for ``sense``, real for ``rss``.
    """
    x = np.asarray(coil_images)
    if method == "rss":
        return np.sqrt(np.sum(np.abs(x) ** 2, axis=0))
    if method == "sense":
        if weights is None:
            raise ValueError("SENSE combination needs the weights of the reference maps")
        return np.sum(np.conj(np.asarray(weights)) * x, axis=0)
    raise ValueError(f"coil combination must be 'sense' or 'rss', got {method!r}")


@dataclass(frozen=True)
class CoilCombiner:
    """How a run's image is made from its k-space: one coil's reconstruction, or every coil's
    combined.

    Attributes
    ----------
    coil_axis : bool
        Whether k-space has a coil axis first (a coil array; False: one uniform coil).
    method : {"sense", "rss"}
        How coil images are combined (ignored with one coil).
    weights : ndarray, shape (n_coils, n, n), or None
        SENSE weights of the reference maps (None with one coil).
    correlation : ndarray, shape (n_coils, n_coils), or None
        Noise correlation of the channels.
    maps : ndarray, shape (n_coils, n, n), or None
        The reference maps (CG-SENSE's encoding; None with one coil).
    """

    coil_axis: bool = False
    method: str = "sense"
    weights: NDArray[np.complex128] | None = None
    correlation: NDArray[np.float64] | None = None
    maps: NDArray[np.complex128] | None = None

    @classmethod
    def for_receive(
        cls, chain: ReceiveChain, *, method: str, n: int, fov_mm: float
    ) -> CoilCombiner:
        """The combiner of ``chain``: SENSE weights of its coils' maps on the ``n`` grid."""
        if chain.coils is None:
            return cls(correlation=chain.correlation)
        maps = chain.coils.maps(n, fov_mm)
        weights = sense_weights(maps, chain.correlation)
        return cls(
            coil_axis=True,
            method=method,
            weights=weights,
            correlation=chain.correlation,
            maps=maps,
        )

    def coil_images(
        self, reconstructor: Reconstructor, kspace: ArrayLike, *, adjoint: bool = False
    ) -> NDArray[np.complex128]:
        """Every coil's image, (n_coils, n, n) (one coil: (1, n, n))."""
        k = np.asarray(kspace)
        stack = k if self.coil_axis else k[None]
        make = reconstructor.adjoint_image if adjoint else reconstructor.reconstruct
        return np.stack([make(kc) for kc in stack])

    def reconstruct(self, reconstructor: Reconstructor, kspace: ArrayLike) -> NDArray:
        """The run's image: ``reconstructor.reconstruct`` itself with one coil, CG-SENSE
        for ``cg`` with ``sense`` and maps, else every coil's image combined."""
        if not self.coil_axis:
            return reconstructor.reconstruct(kspace)
        if reconstructor.method == "cg" and self.method == "sense" and self.maps is not None:
            return reconstructor.reconstruct_sense(
                kspace, self.maps, self.correlation, sense_weights=self.weights
            )
        return self.combine(self.coil_images(reconstructor, kspace))

    def combine(self, coil_images: ArrayLike) -> NDArray:
        """Combine coil images (n_coils, n, n) with the combiner's method."""
        images = np.asarray(coil_images)
        if not self.coil_axis:
            return images[0]
        return combine_coils(
            images,
            method=self.method,  # type: ignore[arg-type]
            weights=self.weights,
        )

    def reference_image(self, reconstructor: Reconstructor, kspace: ArrayLike) -> NDArray:
        """The SNR's reference image: each coil's adjoint, SENSE-combined.

        See :mod:`mrisim.scanner.noise`.
        """
        images = self.coil_images(reconstructor, kspace, adjoint=True)
        if not self.coil_axis:
            return images[0]
        return combine_coils(images, method="sense", weights=self.weights)

    def unit_noise_std(self, reconstructor: Reconstructor) -> NDArray[np.float64]:
        """``sigma_img / sigma`` of the reference image.

        See :func:`mrisim.scanner.noise.image_noise_std`.
        """
        return image_noise_std(reconstructor.weights, self.weights, self.correlation)

    def noise_sigma(
        self,
        reconstructor: Reconstructor,
        gold_kspace: ArrayLike,
        *,
        snr: float | None,
        noise_sigma: float | None,
        rendered_phantom: ArrayLike | None,
    ) -> float:
        """``noise_sigma`` as given (0 for None), or the one that gives the reference image
        ``snr`` (``rendered_phantom``, the phantom on the image grid, gives its signal mask)."""
        if snr is None:
            return float(noise_sigma or 0.0)
        return sigma_for_snr(
            snr,
            self.reference_image(reconstructor, gold_kspace),
            signal_mask(rendered_phantom),  # type: ignore[arg-type]
            self.unit_noise_std(reconstructor),
        )
