"""NUFFT reconstruction: one operator for the gold standard and every estimator.

:class:`NufftOperator` is the discrete model of the continuous Fourier
transform on the :mod:`mrisim.geometry.grid` convention::

    (A x)_p = D^2 sum_r x(r) exp(-i 2 pi k_p . r)        (finufft type 2)
    (A^H y)(r) = D^2 sum_p y_p exp(+i 2 pi k_p . r)      (finufft type 1)

with ``D`` the pixel size, so ``A`` applied to a rendered image approximates
the phantom's analytic k-space (for band-limited content) and ``A^H`` is its
exact adjoint. finufft takes ``omega = 2 pi k D``; the image is mapped to its
mode array ``f[x_mode, y_mode]`` explicitly (:func:`mrisim.geometry.grid.image_to_modes`).
Both plans are made and given their points once and executed many times.

:class:`Reconstructor` turns k-space data into an image:

- ``adjoint``: ``x = A^H (w . y) / D^2 = sum_p w_p y_p exp(i 2 pi k_p . r)``, the
  density-compensated adjoint. The weights are area elements in (cycles/mm)^2
  (:func:`mrisim.scanner.trajectory.density_compensation`), so this is a quadrature of
  the inverse Fourier integral: water reconstructs to intensity 1.
- ``cg``: iterative least squares, conjugate gradients on the normal equations
  ``(A^H W A / D^2 + lambda I) x = A^H W y / D^2`` (``W = diag(w)`` by default,
  or the identity with ``cg_weighted=False``; ``lambda`` the optional Tikhonov
  weight), started from the adjoint image, with the Toeplitz embedding of the
  normal operator (its kernel computed once per trajectory, one FFT pair per
  iteration) and a stopping rule on the relative residual
  (:mod:`mrisim.recon.iterative`). With the weights the normal operator is close
  to the projector onto the sampled disk of k-space, so CG converges in tens of
  iterations; started in the range of ``A^H`` it never adds energy outside the
  sampled disk. With coils and the ``sense`` combination
  :meth:`Reconstructor.reconstruct_sense` solves for one image from every coil
  (CG-SENSE).

Density weights: ``ramp``, ``pipe_menon`` (:func:`mrisim.scanner.trajectory.density_compensation`)
or ``voronoi`` (:func:`mrisim.recon.density.voronoi_weights`).
"""

from __future__ import annotations

from typing import Literal

import finufft
import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.geometry.grid import check_matrix_size, image_to_modes, modes_to_image, pixel_size_mm
from mrisim.recon.density import DensityMethod, density_weights
from mrisim.recon.iterative import (
    DEFAULT_MAX_ITERATIONS,
    DEFAULT_TOLERANCE,
    CgSettings,
    SenseNormal,
    ToeplitzNormal,
    solve_normal_equations,
)

__all__ = ["NufftOperator", "Reconstructor"]


class NufftOperator:
    """The forward model ``A`` (image to k-space) and its adjoint, with plans reused.

    Parameters
    ----------
    kx, ky : array_like
        Sample coordinates in cycles/mm, any (equal) shape; ``|k| D`` should be
        below 1/2 in each axis (finufft accepts up to 3/2, periodically).
    n : int, keyword-only
        Matrix size (even).
    fov_mm : float, keyword-only
        Field of view (mm).
    eps : float, keyword-only
        finufft's requested relative precision.
    """

    def __init__(
        self, kx: ArrayLike, ky: ArrayLike, *, n: int, fov_mm: float, eps: float = 1e-9
    ) -> None:
        kx_arr = np.asarray(kx, dtype=np.float64)
        ky_arr = np.asarray(ky, dtype=np.float64)
        if kx_arr.shape != ky_arr.shape:
            raise ValueError(f"kx and ky shapes differ: {kx_arr.shape} vs {ky_arr.shape}")
        self.n = check_matrix_size(n)
        self.fov_mm = float(fov_mm)
        self.pixel_mm = pixel_size_mm(n, fov_mm)
        self.k_shape = kx_arr.shape
        self.eps = float(eps)
        scale = 2.0 * np.pi * self.pixel_mm
        # finufft keeps references to the point arrays: hold them for the plans' lifetime
        self._x = np.ascontiguousarray((scale * kx_arr).ravel())
        self._y = np.ascontiguousarray((scale * ky_arr).ravel())
        shape = (self.n, self.n)
        # One thread: finufft's multi-threaded spreading adds in a varying order, so two
        # runs of the same scenario would differ in the last bits.
        opts = {"n_trans": 1, "eps": eps, "dtype": "complex128", "nthreads": 1}
        self._type2 = finufft.Plan(2, shape, isign=-1, **opts)
        self._type2.setpts(self._x, self._y)
        self._type1 = finufft.Plan(1, shape, isign=+1, **opts)
        self._type1.setpts(self._x, self._y)
        self._area = self.pixel_mm**2

    @property
    def omega(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """finufft's coordinates ``2 pi k D`` of the samples (rad), flattened."""
        return self._x, self._y

    @property
    def n_samples(self) -> int:
        """Number of k-space samples."""
        return self._x.size

    def forward(self, img: ArrayLike) -> NDArray[np.complex128]:
        """``A x``: image ``img[y, x]`` (n, n) to k-space of shape ``kx.shape``."""
        arr = np.asarray(img)
        if arr.shape != (self.n, self.n):
            raise ValueError(f"image shape {arr.shape} != ({self.n}, {self.n})")
        modes = image_to_modes(arr.astype(np.complex128, copy=False))
        out = self._type2.execute(modes)
        return (self._area * out).reshape(self.k_shape)

    def adjoint(self, kdata: ArrayLike) -> NDArray[np.complex128]:
        """``A^H y``: k-space of ``kx.shape`` (or its size) to an image ``img[y, x]``."""
        arr = np.asarray(kdata, dtype=np.complex128)
        if arr.size != self.n_samples:
            raise ValueError(f"k-space data has {arr.size} samples, expected {self.n_samples}")
        modes = self._type1.execute(np.ascontiguousarray(arr.ravel()))
        return self._area * modes_to_image(modes)


class Reconstructor:
    """k-space data to a complex image, the same way for every estimator.

    Parameters
    ----------
    kx, ky : array_like, shape (n_spokes, n_readout)
        Nominal sample coordinates (cycles/mm).
    n : int, keyword-only
        Matrix size (even).
    fov_mm : float, keyword-only
        Field of view (mm).
    method : {"adjoint", "cg"}, keyword-only
        Density-compensated adjoint, or iterative least squares (CG on the normal equations).
    density : {"ramp", "pipe_menon", "voronoi"}, keyword-only
        Density compensation (:func:`mrisim.recon.density.density_weights`).
    cg_iterations : int, keyword-only
        Most CG iterations.
    cg_tol : float, keyword-only
        CG stops at this relative residual of the normal equations.
    cg_weighted : bool, keyword-only
        Weight the normal equations with the density weights (default) or not.
    tikhonov : float, keyword-only
        Tikhonov weight ``lambda`` of CG (0: none).
    density_iterations : int, keyword-only
        Pipe-Menon iterations.
    eps : float, keyword-only
        finufft precision.
    weights : array_like, keyword-only, optional
        Density weights of the samples (same size as ``kx``), used instead of
        computing them with ``density`` (the moved spokes of a retrospective
        correction, :mod:`mrisim.recon.spoke_correction`).
    """

    def __init__(
        self,
        kx: ArrayLike,
        ky: ArrayLike,
        *,
        n: int,
        fov_mm: float,
        method: Literal["adjoint", "cg"] = "adjoint",
        density: DensityMethod = "ramp",
        cg_iterations: int = DEFAULT_MAX_ITERATIONS,
        cg_tol: float = DEFAULT_TOLERANCE,
        cg_weighted: bool = True,
        tikhonov: float = 0.0,
        density_iterations: int = 10,
        eps: float = 1e-9,
        weights: ArrayLike | None = None,
    ) -> None:
        if method not in ("adjoint", "cg"):
            raise ValueError(f"recon method must be 'adjoint' or 'cg', got {method!r}")
        self.method = method
        self.density = density
        self.cg = CgSettings(
            max_iterations=int(cg_iterations),
            tol=float(cg_tol),
            tikhonov=float(tikhonov),
            weighted=bool(cg_weighted),
        )
        self.density_iterations = int(density_iterations)
        self.operator = NufftOperator(kx, ky, n=n, fov_mm=fov_mm, eps=eps)
        if weights is None:
            weights = density_weights(
                kx, ky, method=density, n=n, fov_mm=fov_mm, iterations=density_iterations
            )
        self.weights = np.asarray(weights, dtype=np.float64).ravel()
        if self.weights.size != self.operator.n_samples:
            raise ValueError(
                f"{self.weights.size} density weights for {self.operator.n_samples} samples"
            )
        self._inv_area = 1.0 / self.operator.pixel_mm**2
        self._toeplitz: ToeplitzNormal | None = None
        #: CG iterations used by the last :meth:`reconstruct` (0 for ``adjoint``).
        self.last_iterations = 0

    @property
    def cg_iterations(self) -> int:
        """Most CG iterations."""
        return self.cg.max_iterations

    @property
    def cg_tol(self) -> float:
        """CG's relative residual tolerance."""
        return self.cg.tol

    @property
    def cg_weighted(self) -> bool:
        """Whether CG's normal equations carry the density weights."""
        return self.cg.weighted

    def with_samples(self, kx: ArrayLike, ky: ArrayLike, *, weights: ArrayLike) -> Reconstructor:
        """The same reconstruction (method, CG settings, grid, precision) of other samples."""
        return Reconstructor(
            kx,
            ky,
            n=self.operator.n,
            fov_mm=self.operator.fov_mm,
            method=self.method,
            density=self.density,
            cg_iterations=self.cg.max_iterations,
            cg_tol=self.cg.tol,
            cg_weighted=self.cg.weighted,
            tikhonov=self.cg.tikhonov,
            density_iterations=self.density_iterations,
            eps=self.operator.eps,
            weights=weights,
        )

    @property
    def cg_weights(self) -> NDArray[np.float64]:
        """``W`` of the normal equations: the density weights, or ones."""
        return self.weights if self.cg.weighted else np.ones_like(self.weights)

    @property
    def toeplitz(self) -> ToeplitzNormal:
        """``A^H W A / D^2`` by its Toeplitz embedding (its kernel made on first use)."""
        if self._toeplitz is None:
            x, y = self.operator.omega
            self._toeplitz = ToeplitzNormal(
                x, y, n=self.operator.n, pixel_mm=self.operator.pixel_mm, weights=self.cg_weights
            )
        return self._toeplitz

    def adjoint_image(self, kdata: ArrayLike) -> NDArray[np.complex128]:
        """``A^H (w . y) / D^2``: the density-compensated adjoint reconstruction."""
        y = np.asarray(kdata, dtype=np.complex128).ravel()
        return self._inv_area * self.operator.adjoint(self.weights * y)

    def _rhs(self, kdata: ArrayLike) -> NDArray[np.complex128]:
        """``A^H W y / D^2`` of CG."""
        if self.cg.weighted:
            return self.adjoint_image(kdata)
        y = np.asarray(kdata, dtype=np.complex128).ravel()
        return self._inv_area * self.operator.adjoint(y)

    def reconstruct(self, kdata: ArrayLike) -> NDArray[np.complex128]:
        """Reconstruct ``img[y, x]`` (n, n), complex, in the phantom's intensity units."""
        x0 = self.adjoint_image(kdata)
        self.last_iterations = 0
        if self.method == "adjoint":
            return x0
        image, self.last_iterations = solve_normal_equations(
            self.toeplitz, self._rhs(kdata), x0, self.cg
        )
        return image

    def reconstruct_sense(
        self,
        kspace: ArrayLike,
        maps: ArrayLike,
        correlation: ArrayLike | None = None,
        *,
        sense_weights: ArrayLike,
    ) -> NDArray[np.complex128]:
        """CG-SENSE: one image from every coil's k-space ``(n_coils, ...)``.

        Parameters
        ----------
        kspace : array_like, shape (n_coils, n_spokes, n_readout)
            Every coil's samples.
        maps : array_like, shape (n_coils, n, n)
            The reference sensitivity maps.
        correlation : array_like, shape (n_coils, n_coils), optional
            The channels' noise correlation.
        sense_weights : array_like, shape (n_coils, n, n)
            The SENSE combination weights ``u`` of the start, ``sum_c conj(u_c) x_c`` of
            the coils' adjoint images
            (:func:`mrisim.recon.coil_combination.sense_weights`).
        """
        k = np.asarray(kspace)
        normal = SenseNormal(self.toeplitz, maps, correlation)
        adjoints = np.stack([self.adjoint_image(kc) for kc in k])
        start = np.sum(np.conj(np.asarray(sense_weights)) * adjoints, axis=0)
        coil_rhs = adjoints if self.cg.weighted else np.stack([self._rhs(kc) for kc in k])
        image, self.last_iterations = solve_normal_equations(
            normal, normal.combine(coil_rhs), start, self.cg, preconditioner=normal.gain
        )
        return image
