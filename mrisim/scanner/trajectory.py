"""Radial k-space trajectories: spoke angles, readout samples and density compensation.

A spoke is a full line through the k-space centre at angle ``phi`` (direction
``(cos phi, sin phi)``), sampled at ``n_readout = oversampling * n`` points
``k_r = (m - n_readout/2) dk`` for ``m = 0 .. n_readout-1``, with
``dk = 1 / (oversampling * fov_mm)``. So ``k_r`` runs from ``-k_max`` to
``k_max - dk`` with ``k_max = n / (2 fov_mm)``, and finufft's
``omega = 2 pi k D`` stays in ``[-pi, pi)`` along the nominal spokes. The sample
``m = n_readout/2`` is the k-space centre.

Angles over ``[0, pi)`` cover the plane once (each line gives both ``+k`` and
``-k``): sequential ``s pi / n_spokes``; golden ``180 deg / phi_g``
(111.246 deg, Winkelmann 2007); tiny golden ``180 deg / (phi_g + N - 1)``
(Wundrak 2016; N = 1 is the golden angle), taken modulo 180 deg.

Density compensation weights are area elements in (cycles/mm)^2, so that
``sum_p w_p F(k_p) exp(i 2 pi k_p . r)`` approximates the inverse Fourier
integral of ``F`` over the sampled disk: the reconstruction reproduces the
object's intensity, and ``sum w`` is the sampled area ``pi k_max^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.geometry.grid import check_matrix_size, pixel_size_mm

__all__ = [
    "GOLDEN_RATIO",
    "Ordering",
    "RadialTrajectory",
    "golden_angle_rad",
    "nyquist_spokes",
    "density_compensation",
]

GOLDEN_RATIO = (1.0 + math.sqrt(5.0)) / 2.0

Ordering = Literal["sequential", "golden", "tiny_golden"]

#: Centre-sample weight as a fraction of ``dk^2 dphi`` (see :func:`_ramp_weights`).
CENTRE_WEIGHT_FRACTION = 1.0 / 6.0


def nyquist_spokes(n: int) -> int:
    """Smallest spoke count that samples a matrix of ``n`` at Nyquist: ``ceil(pi/2 n)``.

    At ``k_max = n / (2 FOV)`` the arc between neighbouring full-line spokes is
    ``k_max pi / n_spokes``; it is at most the Cartesian ``1/FOV`` when
    ``n_spokes >= pi n / 2``.
    """
    return math.ceil(math.pi / 2.0 * check_matrix_size(n))


def golden_angle_rad(tiny_golden_n: int = 1) -> float:
    """The (tiny) golden angle ``pi / (phi_g + N - 1)`` in radians; N = 1 is 111.246 deg."""
    if int(tiny_golden_n) != tiny_golden_n or tiny_golden_n < 1:
        raise ValueError(f"tiny_golden_n must be an integer >= 1, got {tiny_golden_n!r}")
    return math.pi / (GOLDEN_RATIO + int(tiny_golden_n) - 1)


@dataclass(frozen=True, kw_only=True)
class RadialTrajectory:
    """A 2D radial acquisition.

    Parameters
    ----------
    n_spokes : int
        Number of spokes (>= 1).
    n : int
        Image matrix size (even).
    fov_mm : float
        Field of view (mm).
    oversampling : int
        Readout oversampling factor (>= 1); 2 by default.
    ordering : {"sequential", "golden", "tiny_golden"}
        Spoke angle ordering.
    tiny_golden_n : int or None
        N of the tiny golden angle ``180 / (phi_g + N - 1)`` deg (used by
        ``tiny_golden`` only; default 5, i.e. 49.75 deg).
    """

    n_spokes: int
    n: int
    fov_mm: float
    oversampling: int = 2
    ordering: Ordering = "sequential"
    tiny_golden_n: int | None = None

    def __post_init__(self) -> None:
        check_matrix_size(self.n)
        if int(self.n_spokes) != self.n_spokes or self.n_spokes < 1:
            raise ValueError(f"n_spokes must be a positive integer, got {self.n_spokes!r}")
        if not self.fov_mm > 0:
            raise ValueError(f"fov_mm must be positive, got {self.fov_mm!r}")
        if int(self.oversampling) != self.oversampling or self.oversampling < 1:
            raise ValueError(f"oversampling must be an integer >= 1, got {self.oversampling!r}")
        if self.ordering not in ("sequential", "golden", "tiny_golden"):
            raise ValueError(
                f"ordering must be sequential, golden or tiny_golden, got {self.ordering!r}"
            )
        if self.tiny_golden_n is not None:
            golden_angle_rad(self.tiny_golden_n)  # validates

    @property
    def angle_increment_rad(self) -> float:
        """Angle between consecutive spokes in acquisition order (rad)."""
        if self.ordering == "sequential":
            return math.pi / self.n_spokes
        if self.ordering == "golden":
            return golden_angle_rad(1)
        return golden_angle_rad(5 if self.tiny_golden_n is None else self.tiny_golden_n)

    @property
    def angles_rad(self) -> NDArray[np.float64]:
        """Spoke angles in acquisition order, shape (n_spokes,), in ``[0, pi)``."""
        s = np.arange(self.n_spokes, dtype=np.float64)
        return np.mod(s * self.angle_increment_rad, math.pi)

    @property
    def n_readout(self) -> int:
        """Samples per spoke, ``oversampling * n``."""
        return int(self.oversampling) * int(self.n)

    @property
    def dk_per_mm(self) -> float:
        """Readout sample spacing ``1 / (oversampling * fov_mm)`` in cycles/mm."""
        return 1.0 / (self.oversampling * self.fov_mm)

    @property
    def k_max_per_mm(self) -> float:
        """``n / (2 fov_mm)`` in cycles/mm."""
        return self.n / (2.0 * self.fov_mm)

    @property
    def readout_k_per_mm(self) -> NDArray[np.float64]:
        """Signed radial positions ``(m - n_readout/2) dk``, from ``-k_max`` to ``k_max - dk``."""
        m = np.arange(self.n_readout, dtype=np.float64)
        return (m - self.n_readout // 2) * self.dk_per_mm

    def kspace_nominal(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Nominal sample coordinates ``(kx, ky)``, each (n_spokes, n_readout), cycles/mm."""
        phi = self.angles_rad[:, None]
        k_r = self.readout_k_per_mm[None, :]
        return k_r * np.cos(phi), k_r * np.sin(phi)

    def density_compensation(
        self, *, method: Literal["ramp", "pipe_menon"] = "ramp", iterations: int = 10
    ) -> NDArray[np.float64]:
        """Weights for :meth:`kspace_nominal`; see :func:`density_compensation`."""
        kx, ky = self.kspace_nominal()
        return density_compensation(
            kx, ky, method=method, n=self.n, fov_mm=self.fov_mm, iterations=iterations
        )


def _ramp_weights(kx: NDArray[np.float64], ky: NDArray[np.float64]) -> NDArray[np.float64]:
    """Analytic radial area elements ``|k| dk dphi``, with the centre weight fixed.

    ``dk`` is the readout spacing (read from the first spoke) and
    ``dphi = pi / n_spokes`` (full lines over ``[0, pi)``). Each line's weighted
    sum ``sum_m |m| dk^2 g(m dk)`` is the trapezoidal rule for
    ``int |k| g(k) dk``, whose integrand has a kink at 0; the Euler-Maclaurin
    correction of the two half-lines is ``2 x dk^2 g(0) / 12``, so the centre
    sample of each spoke gets ``dk^2 dphi / 6`` (``|k|`` replaced by ``dk/6``).
    Compared with the Voronoi choice ``dk/4`` this removes an O(dk^2) offset,
    which for the 190 mm water disk at dk = 1/500 per mm is about 3 % of the
    intensity (measured in tests/recon/test_recon.py).
    """
    if kx.ndim != 2 or kx.shape[1] < 2:
        raise ValueError("ramp weights need kx, ky of shape (n_spokes, n_readout >= 2)")
    n_spokes = kx.shape[0]
    kr = np.hypot(kx, ky)
    dk = float(np.hypot(kx[0, 1] - kx[0, 0], ky[0, 1] - ky[0, 0]))
    if not dk > 0:
        raise ValueError("the readout samples of the first spoke must be distinct")
    dphi = math.pi / n_spokes
    radial = np.where(kr < 0.5 * dk, CENTRE_WEIGHT_FRACTION * dk, kr)
    return radial * dk * dphi


def _pipe_menon_weights(
    kx: NDArray[np.float64],
    ky: NDArray[np.float64],
    *,
    n: int,
    fov_mm: float,
    iterations: int,
    eps: float = 1e-7,
) -> NDArray[np.float64]:
    """Pipe & Menon (MRM 1999) fixed-point iteration ``w <- w / (C * w)``.

    ``C * w`` at the sample points is computed with a finufft type-1 / type-2
    pair on a ``2n x 2n`` mode grid of spacing ``D/2`` (so the implied k-space
    periodicity ``4 k_max`` leaves no wrap-around between samples), with a
    Gaussian image-domain window ``g(r) = exp(-|r|^2 / (2 s^2))``,
    ``s = fov_mm / 6`` (3 sigma at the FOV edge) between them. That makes ``C``
    the smooth, positive kernel ``FT(g)`` of width ``1 / (2 pi s)`` (about two
    readout steps) instead of a ringing sinc.

    The iteration starts from the analytic ramp (for (n_spokes, n_readout)
    input). Its fixed point is not unique near the centre, where all spokes
    cross: started from ``w = 1`` it drifts to about 4x the centre weight that
    integrates correctly (Euler-Maclaurin, :func:`_ramp_weights`) and the water
    of the ACR phantom comes out 12 % too bright (measured at n = 256). From
    the ramp it keeps the centre and corrects the rest, e.g. the uneven
    angular spacing of golden-angle orderings. Each spoke is continued past
    both ends by a few samples (4 kernel widths) for the iteration only, so
    that the outermost samples are not inflated where the kernel reaches past
    the sampled disk; their weights are dropped afterwards.

    The converged ``w`` satisfies ``sum_q w_q C(k_p - k_q) = 1``; since
    ``sum_m g(m D/2) exp(...)`` is ``FT(g) / (D/2)^2`` the weights are area
    elements times ``(D/2)^2``, so dividing by ``(D/2)^2`` gives the absolute
    scale (cycles/mm)^2 of :func:`_ramp_weights`.
    """
    m = 2 * n
    d_half = pixel_size_mm(n, fov_mm) / 2.0
    sigma = fov_mm / 6.0
    if kx.ndim == 2 and kx.shape[1] >= 2:
        # Extend every spoke past both ends so that the edge samples see the same
        # neighbourhood as interior ones; only the original samples' weights are kept.
        dk = float(np.hypot(kx[0, 1] - kx[0, 0], ky[0, 1] - ky[0, 0]))
        pad = int(np.ceil(4.0 / (2.0 * np.pi * sigma) / dk))
        kx_ext, ky_ext = _extend_spokes(kx, pad), _extend_spokes(ky, pad)
        w = _ramp_weights(kx_ext, ky_ext).ravel() * d_half**2
    else:
        pad = 0
        kx_ext, ky_ext = kx, ky
        w = np.ones(kx.size)
    x = np.ascontiguousarray((2 * np.pi * d_half * kx_ext).ravel())
    y = np.ascontiguousarray((2 * np.pi * d_half * ky_ext).ravel())
    idx = np.arange(m) - m // 2
    r2 = (idx[:, None] ** 2 + idx[None, :] ** 2) * d_half**2
    window = np.exp(-r2 / (2.0 * sigma**2)).astype(np.complex128)

    # finufft loads here, with the one density that needs it, so that reading a scenario
    # (whose defaults come from the reconstruction modules) stays free of compiled kernels.
    import finufft

    # nthreads=1: deterministic (see mrisim.recon.nufft)
    opts = {"n_trans": 1, "eps": eps, "dtype": "complex128", "nthreads": 1}
    spread = finufft.Plan(1, (m, m), isign=+1, **opts)
    spread.setpts(x, y)
    interp = finufft.Plan(2, (m, m), isign=-1, **opts)
    interp.setpts(x, y)

    for _ in range(int(iterations)):
        conv = interp.execute(window * spread.execute(w.astype(np.complex128))).real
        w = w / np.maximum(conv, 1e-300)
    w = w.reshape(kx_ext.shape)
    if pad:
        w = w[:, pad:-pad]
    return w / d_half**2


def _extend_spokes(k: NDArray[np.float64], pad: int) -> NDArray[np.float64]:
    """Continue each straight spoke (row) by ``pad`` evenly spaced samples at both ends."""
    step = k[:, 1:2] - k[:, 0:1]
    before = k[:, 0:1] + step * np.arange(-pad, 0)[None, :]
    after = k[:, -1:] + step * np.arange(1, pad + 1)[None, :]
    return np.hstack([before, k, after])


def density_compensation(
    kx: ArrayLike,
    ky: ArrayLike,
    *,
    method: Literal["ramp", "pipe_menon"] = "ramp",
    n: int,
    fov_mm: float,
    iterations: int = 10,
) -> NDArray[np.float64]:
    """Density compensation weights (area elements, (cycles/mm)^2) for radial samples.

    Parameters
    ----------
    kx, ky : array_like, shape (n_spokes, n_readout)
        Sample coordinates in cycles/mm, one spoke per row (full lines through 0).
    method : {"ramp", "pipe_menon"}
        ``ramp``: the analytic ``|k| dk pi/n_spokes`` with a centre weight of
        ``dk^2 pi/(6 n_spokes)`` per spoke (assumes evenly spread angles).
        ``pipe_menon``: the iterative method, valid for any ordering.
    n : int
        Image matrix size (sets Pipe-Menon's grid).
    fov_mm : float
        Field of view (mm).
    iterations : int
        Pipe-Menon iterations (ignored by ``ramp``).

    Returns
    -------
    ndarray, same shape as ``kx``
        Positive, finite weights; ``sum w`` is about ``pi k_max^2``.
    """
    kx_arr = np.asarray(kx, dtype=np.float64)
    ky_arr = np.asarray(ky, dtype=np.float64)
    if kx_arr.shape != ky_arr.shape:
        raise ValueError(f"kx and ky shapes differ: {kx_arr.shape} vs {ky_arr.shape}")
    if method == "ramp":
        return _ramp_weights(kx_arr, ky_arr)
    if method == "pipe_menon":
        if int(iterations) < 1:
            raise ValueError(f"iterations must be >= 1, got {iterations!r}")
        return _pipe_menon_weights(
            kx_arr, ky_arr, n=check_matrix_size(n), fov_mm=fov_mm, iterations=iterations
        )
    raise ValueError(f"density method must be 'ramp' or 'pipe_menon', got {method!r}")
