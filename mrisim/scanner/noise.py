"""Thermal noise of the receive chain: complex Gaussian k-space noise, coil covariance, SNR.

Model (``docs/conventions.md``, "Receive chain"): every recorded k-space
sample of coil ``j`` gets ``n_j = sigma (u_j + i v_j)``, ``u, v`` real Gaussian
with covariance ``C`` between the coils and independent between samples and
between the real and imaginary parts: each real component has standard
deviation ``sigma`` (the ``noise_sigma`` of a scenario, in the units of the
k-space signal, intensity x mm^2), and ``E[n n^H] = 2 sigma^2 C``. ``C`` has
ones on its diagonal; between two elements at distance ``d`` it is
``rho^(d / d_adj)`` (``rho`` the correlation of adjacent elements, ``d_adj``
their distance): an exponential kernel of the distance, positive definite for
any ``0 <= rho < 1``.

SNR. An image SNR fixes ``sigma`` through a reference reconstruction, the same
whatever the run's own reconstruction or coil combination: the
density-compensated NUFFT adjoint of each coil, combined with the reference
maps and ``C`` (SENSE, Roemer's optimal combination at full sampling). Its
noise at pixel ``r`` has, in each real component, the variance

    sigma_img(r)^2 = sigma^2 sum_p w_p^2 / (s(r)^H C^-1 s(r))

(``w_p`` the density weights, ``s(r)`` the coil sensitivities; for one uniform
coil ``sigma^2 sum_p w_p^2``). The SNR is the mean magnitude of the
noise-free, motion-free reference image over the signal region divided by the
root mean square of ``sigma_img`` there; the signal region is where the
rendered phantom is at least half its maximum, eroded by
:data:`MASK_EROSION_PIXELS` pixels (for the ACR phantom: its water, without
the edges where the reconstruction rings).

Realisations are drawn lazily from ``SeedSequence(entropy, spawn_key=(i,))``:
realisation 0 is the one every estimator shares when noise is paired (and the
one of the noise floor); with independent noise estimator ``i`` of a run gets
realisation ``i + 1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

__all__ = [
    "MASK_EROSION_PIXELS",
    "ThermalNoise",
    "element_correlation",
    "signal_mask",
    "image_noise_std",
    "snr_of",
    "sigma_for_snr",
]

#: Pixels the signal region is eroded by (the reconstruction rings at edges).
MASK_EROSION_PIXELS = 3


def element_correlation(positions_mm: ArrayLike, rho: float) -> NDArray[np.float64]:
    """``C_ij = rho^(|p_i - p_j| / d_adj)``: the noise correlation of elements at ``positions_mm``.

    Parameters
    ----------
    positions_mm : array_like, shape (n_coils, 3)
        Element positions.
    rho : float
        Correlation of the two closest elements, in [0, 1).

    Returns
    -------
    ndarray, shape (n_coils, n_coils)
        The identity for ``rho = 0`` or a single element.
    """
    p = np.asarray(positions_mm, dtype=np.float64).reshape(-1, 3)
    if not 0.0 <= rho < 1.0:
        raise ValueError(f"rho must be in [0, 1), got {rho!r}")
    n = p.shape[0]
    if n == 1 or rho == 0.0:
        return np.eye(n)
    dist = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    d_adj = dist[dist > 0].min()
    return rho ** (dist / d_adj)


@dataclass(frozen=True)
class ThermalNoise:
    """Complex Gaussian k-space noise for every coil.

    Attributes
    ----------
    sigma : float
        Standard deviation of each real component of one channel's sample.
    correlation : ndarray, shape (n_coils, n_coils)
        ``C`` (ones on the diagonal).
    entropy : int
        Seed of the realisations (drawn from the run's Generator).
    pairing : {"paired", "independent"}
        The same realisation for every estimator, or one each.
    """

    sigma: float
    correlation: NDArray[np.float64]
    entropy: int
    pairing: str = "paired"

    def __post_init__(self) -> None:
        c = np.asarray(self.correlation, dtype=np.float64)
        object.__setattr__(self, "correlation", c.reshape(c.shape[0], c.shape[0]))

    @property
    def n_coils(self) -> int:
        """Number of channels."""
        return int(self.correlation.shape[0])

    def index_for(self, estimator_index: int) -> int:
        """Realisation of the ``estimator_index``-th estimator of the run (0 when paired)."""
        return 0 if self.pairing == "paired" else int(estimator_index) + 1

    def realisation(
        self, index: int, shape: tuple[int, ...], *, stream: int = 0
    ) -> NDArray[np.complex128]:
        """Noise of shape ``(n_coils, *shape)``.

        Parameters
        ----------
        index : int
            The realisation (see :meth:`index_for`); 0 is the shared one.
        shape : tuple of int
            Per-coil shape, e.g. (n_spokes, n_readout).
        stream : int
            A separate stream of the same realisation (1: the reacquired spokes).
        """
        seq = np.random.SeedSequence(self.entropy, spawn_key=(int(index), int(stream)))
        rng = np.random.default_rng(seq)
        z = rng.standard_normal((2, self.n_coils, *shape))
        chol = np.linalg.cholesky(self.correlation)
        white = z[0] + 1j * z[1]
        return self.sigma * np.tensordot(chol, white, axes=(1, 0))


def signal_mask(rendered: ArrayLike) -> NDArray[np.bool_]:
    """The signal region: rendered phantom >= half its maximum, eroded by a few pixels."""
    img = np.asarray(rendered, dtype=np.float64)
    bright = img >= 0.5 * img.max()
    return ndimage.binary_erosion(bright, iterations=MASK_EROSION_PIXELS)


def image_noise_std(
    weights: ArrayLike,
    combination: ArrayLike | None = None,
    correlation: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """``sigma_img(r) / sigma`` of an adjoint reconstruction combined linearly.

    For ``x(r) = sum_c conj(u_c(r)) x_c(r)`` the variance of each real
    component is ``sigma^2 sum_p w_p^2 u(r)^H C u(r)``; with the SENSE weights
    (:func:`mrisim.recon.coil_combination.sense_weights`) that is the module
    docstring's ``sigma^2 sum_p w_p^2 / (s^H C^-1 s)``.

    Parameters
    ----------
    weights : array_like
        Density weights of every sample (any shape).
    combination : array_like, shape (n_coils, n, n), optional
        The combination weights ``u``; None for one uniform coil.
    correlation : array_like, shape (n_coils, n_coils), optional
        ``C``; default the identity.

    Returns
    -------
    ndarray
        A scalar array for one uniform coil, else shape (n, n).
    """
    w2 = float(np.sum(np.asarray(weights, dtype=np.float64) ** 2))
    if combination is None:
        return np.asarray(np.sqrt(w2))
    u = np.asarray(combination, dtype=np.complex128)
    c = np.eye(u.shape[0]) if correlation is None else np.asarray(correlation, np.float64)
    c_u = np.tensordot(c, u, axes=(1, 0))
    return np.sqrt(w2 * np.real(np.sum(np.conj(u) * c_u, axis=0)))


def snr_of(reference_image: ArrayLike, mask: ArrayLike, noise_std: ArrayLike) -> float:
    """Mean ``|x|`` over the mask over the RMS of the noise std over the mask."""
    m = np.asarray(mask, dtype=bool)
    std = np.broadcast_to(np.asarray(noise_std, dtype=np.float64), m.shape)
    signal = float(np.mean(np.abs(np.asarray(reference_image))[m]))
    return signal / float(np.sqrt(np.mean(std[m] ** 2)))


def sigma_for_snr(
    snr: float, reference_image: ArrayLike, mask: ArrayLike, unit_noise_std: ArrayLike
) -> float:
    """The k-space ``sigma`` that gives the reference image this SNR (module docstring).

    ``unit_noise_std`` is :func:`image_noise_std`, the image noise for ``sigma = 1``.
    """
    if not snr > 0:
        raise ValueError(f"snr must be positive, got {snr!r}")
    return snr_of(reference_image, mask, unit_noise_std) / float(snr)
