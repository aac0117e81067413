"""Iterative least-squares reconstruction: the Toeplitz normal operator, CG and CG-SENSE.

The reconstruction solves the (density-weighted, optionally Tikhonov-regularised)
normal equations of the NUFFT model of :mod:`mrisim.recon.nufft`::

    (E^H (C^-1 x W) E / D^2 + lambda I) x = E^H (C^-1 x W) y / D^2

with ``E x = [A (s_c x)]_c`` the SENSE encoding (one uniform coil: ``E = A``),
``A`` the NUFFT (a factor ``D^2``, the pixel area), ``W = diag(w)`` the density
weights (area elements, so that ``A^H W A / D^2`` is close to the projector onto
the sampled disk of k-space, and ``lambda`` is in the units of the image: about
the fraction of each pixel's own energy the penalty weighs), ``C`` the noise
correlation of the channels and ``s_c`` the reference maps: CG-SENSE
(Pruessmann et al., MRM 46:638, 2001), the weights playing the part of their
density correction ``D`` and the pixels' combined sensitivity ``s^H C^-1 s``
their intensity correction (here the diagonal preconditioner of CG).

**Toeplitz embedding.** In finufft's mode space (``f[x_mode, y_mode]``,
:func:`mrisim.geometry.grid.image_to_modes`) the normal operator
``A^H W A / D^2`` is a convolution: ``(T f)[m] = sum_m' t[m - m'] f[m']`` with
the kernel

    t[j] = D^2 sum_p w_p exp(+i omega_p . j),    j in [-n, n)^2,

one finufft type-1 transform of the weights on a ``2n x 2n`` mode grid, computed
once per trajectory (and weights). Embedded in a circulant of size ``2n``, each
application is one zero-padded FFT pair and a product with the kernel's FFT: no
NUFFT in the iterations. Its agreement with ``A^H W A / D^2`` applied through
finufft is tested (``tests/recon/test_iterative.py``).

**Stopping.** scipy's :func:`scipy.sparse.linalg.cg` (a tested implementation),
started from the density-compensated adjoint (SENSE-combined with coils), stops
when the residual of the normal equations is at most ``tol`` times its right-hand
side, ``||b - M x|| <= tol ||b||``, or after ``max_iterations``; the iterations
used are recorded. The default tolerance (:data:`DEFAULT_TOLERANCE`, 1e-4) was
chosen on the hybrid pass's scenario of ``docs/receive.md``: a tighter one is not
better, since the iteration then fits what no image on the grid explains (the
analytic phantom's k-space is not band-limited, and unregularised least squares
near Nyquist is ill-conditioned), and a looser one stops near the adjoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.linalg import LinearOperator, cg

__all__ = [
    "DEFAULT_TOLERANCE",
    "DEFAULT_MAX_ITERATIONS",
    "NOISY_TIKHONOV",
    "CgSettings",
    "ToeplitzNormal",
    "SenseNormal",
    "solve_normal_equations",
]

#: Default relative residual of the normal equations at which CG stops.
DEFAULT_TOLERANCE = 1e-4

#: Default most CG iterations.
DEFAULT_MAX_ITERATIONS = 100

#: Default Tikhonov weight of a scenario with thermal noise (without: 0). Unregularised least
#: squares near Nyquist amplifies the noise many times (``docs/receive.md``).
NOISY_TIKHONOV = 0.03


@dataclass(frozen=True)
class CgSettings:
    """How CG solves the normal equations.

    Attributes
    ----------
    max_iterations : int
        At most this many iterations (>= 1).
    tol : float
        Stop at ``||b - M x|| <= tol ||b||``.
    tikhonov : float
        ``lambda`` of the penalty ``lambda ||x||^2`` (0: none).
    weighted : bool
        Weight the normal equations with the density weights (else ``W = I``).
    """

    max_iterations: int = DEFAULT_MAX_ITERATIONS
    tol: float = DEFAULT_TOLERANCE
    tikhonov: float = 0.0
    weighted: bool = True

    def __post_init__(self) -> None:
        if int(self.max_iterations) < 1:
            raise ValueError(f"cg iterations must be >= 1, got {self.max_iterations!r}")
        if not self.tol > 0:
            raise ValueError(f"cg tolerance must be positive, got {self.tol!r}")
        if not self.tikhonov >= 0:
            raise ValueError(f"tikhonov must be >= 0, got {self.tikhonov!r}")


class ToeplitzNormal:
    """``A^H W A / D^2`` on images ``img[y, x]`` (n, n), by its Toeplitz embedding.

    Parameters
    ----------
    omega_x, omega_y : array_like
        finufft's sample coordinates ``2 pi k D`` (rad), any equal shape.
    n : int, keyword-only
        Matrix size.
    pixel_mm : float, keyword-only
        Pixel size ``D`` (mm).
    weights : array_like, keyword-only
        ``w_p``, one per sample.
    eps : float, keyword-only
        finufft precision of the kernel.
    """

    def __init__(
        self,
        omega_x: ArrayLike,
        omega_y: ArrayLike,
        *,
        n: int,
        pixel_mm: float,
        weights: ArrayLike,
        eps: float = 1e-12,
    ) -> None:
        x = np.ascontiguousarray(np.asarray(omega_x, dtype=np.float64).ravel())
        y = np.ascontiguousarray(np.asarray(omega_y, dtype=np.float64).ravel())
        w = np.asarray(weights, dtype=np.float64).ravel()
        if not x.size == y.size == w.size:
            raise ValueError(f"{x.size}, {y.size} coordinates and {w.size} weights differ")
        self.n = int(n)
        m = 2 * self.n
        # finufft loads here, not with the module, so that reading a scenario (which takes
        # the solver's defaults from this module) stays free of the compiled kernels.
        import finufft

        # nthreads=1: deterministic (see mrisim.recon.nufft)
        kernel = finufft.nufft2d1(
            x, y, w.astype(np.complex128), (m, m), isign=+1, eps=eps, nthreads=1
        )
        # t[j] for j = -n .. n-1 at index j + n; the circulant's first column is t[j mod 2n]
        self._kernel_hat = scipy.fft.fft2(np.fft.ifftshift(pixel_mm**2 * kernel))

    def apply_modes(self, modes: NDArray[np.complex128]) -> NDArray[np.complex128]:
        """``T f`` for mode arrays ``(..., n, n)``: one zero-padded FFT pair, pruned.

        The 2n x 2n FFT of the zero-padded modes transforms only the n rows
        that are not zero along the last axis, and the inverse only the n rows
        that are kept: 3n 1D transforms each way instead of 4n, the same
        result up to rounding.
        """
        n, m = self.n, 2 * self.n
        rows = scipy.fft.fft(modes, n=m, axis=-1)  # (..., n, 2n), zero-padded
        spectrum = scipy.fft.fft(rows, n=m, axis=-2)  # (..., 2n, 2n)
        spectrum *= self._kernel_hat
        kept = scipy.fft.ifft(spectrum, axis=-2, overwrite_x=True)[..., :n, :]
        return scipy.fft.ifft(kept, axis=-1)[..., :n]

    def __call__(self, img: ArrayLike) -> NDArray[np.complex128]:
        """``A^H W A x / D^2`` for an image ``img[y, x]`` (n, n), or a stack (..., n, n)."""
        arr = np.asarray(img, dtype=np.complex128)
        # mrisim.geometry.grid.image_to_modes and its inverse, on the last two axes
        modes = np.flip(arr, axis=-2).swapaxes(-1, -2)
        out = self.apply_modes(modes)
        return np.flip(out.swapaxes(-1, -2), axis=-2)


class SenseNormal:
    """``E^H (C^-1 x W) E / D^2`` of CG-SENSE on images, from one :class:`ToeplitzNormal`.

    ``sum_{c,d} conj(s_c) (C^-1)_{cd} T (s_d x)``: one FFT pair per coil.

    Parameters
    ----------
    toeplitz : ToeplitzNormal
        ``A^H W A / D^2`` of the trajectory (the same for every coil).
    maps : array_like, shape (n_coils, n, n)
        Reference sensitivity maps ``s_c``.
    correlation : array_like, shape (n_coils, n_coils), optional
        Noise correlation ``C`` (default the identity).
    """

    def __init__(
        self, toeplitz: ToeplitzNormal, maps: ArrayLike, correlation: ArrayLike | None = None
    ) -> None:
        self.toeplitz = toeplitz
        self.maps = np.asarray(maps, dtype=np.complex128)
        n_coils = self.maps.shape[0]
        c = np.eye(n_coils) if correlation is None else np.asarray(correlation, np.float64)
        self.inv_correlation = np.linalg.inv(c)
        #: ``s(r)^H C^-1 s(r)``: the diagonal of the operator up to the trajectory's own.
        self.gain = np.real(
            np.einsum("cyx,cd,dyx->yx", np.conj(self.maps), self.inv_correlation, self.maps)
        )

    def combine(self, coil_images: ArrayLike) -> NDArray[np.complex128]:
        """``sum_{c,d} conj(s_c) (C^-1)_{cd} x_d``: coil images (n_coils, n, n) to one."""
        x = np.asarray(coil_images, dtype=np.complex128)
        mixed = np.tensordot(self.inv_correlation, x, axes=(1, 0))
        return np.sum(np.conj(self.maps) * mixed, axis=0)

    def __call__(self, img: ArrayLike) -> NDArray[np.complex128]:
        """The operator on one image (n, n)."""
        return self.combine(self.toeplitz(self.maps * np.asarray(img)[None]))


def solve_normal_equations(
    normal: ToeplitzNormal | SenseNormal,
    rhs: NDArray[np.complex128],
    x0: NDArray[np.complex128],
    settings: CgSettings,
    *,
    preconditioner: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.complex128], int]:
    """CG on ``(normal + lambda I) x = rhs`` from ``x0``: the image and the iterations used.

    Parameters
    ----------
    normal : ToeplitzNormal or SenseNormal
        The normal operator on (n, n) images.
    rhs : ndarray, shape (n, n)
        ``b``.
    x0 : ndarray, shape (n, n)
        Starting image.
    settings : CgSettings
        Iterations, tolerance, ``lambda``.
    preconditioner : ndarray, shape (n, n), optional
        A positive diagonal ``P``, the approximate diagonal of the operator; CG
        is preconditioned with ``1 / (P + lambda)``.
    """
    shape = rhs.shape
    size = rhs.size
    lam = float(settings.tikhonov)

    def matvec(v: NDArray) -> NDArray:
        img = np.reshape(v, shape)
        return (normal(img) + lam * img).ravel()

    lin = LinearOperator((size, size), matvec=matvec, dtype=np.complex128)
    m_op = None
    if preconditioner is not None:
        inv = 1.0 / (np.maximum(preconditioner, 1e-12 * preconditioner.max()) + lam)
        inv_flat = inv.ravel()
        m_op = LinearOperator((size, size), matvec=lambda v: inv_flat * v, dtype=np.complex128)
    count = [0]

    def _count(_xk: NDArray) -> None:
        count[0] += 1

    sol, _info = cg(
        lin,
        rhs.ravel(),
        x0=x0.ravel(),
        rtol=settings.tol,
        atol=0.0,
        maxiter=int(settings.max_iterations),
        M=m_op,
        callback=_count,
    )
    return sol.reshape(shape), count[0]
