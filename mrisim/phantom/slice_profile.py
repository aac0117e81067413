"""Slice profiles of a slice-selective excitation: ``p(w)`` across the slab and its transform.

``w`` is the distance from the slab's centre along the slice normal (mm). A
profile is given by its weight ``p(w)`` (the excited fraction, 1 at the centre
of a rectangular slab) and its Fourier transform
``P(f) = integral p(w) exp(-i 2 pi f w) dw`` (``f`` in cycles/mm, ``P`` real
and even since ``p`` is even). ``P(0)``, the integral of the profile, is the
profile's effective thickness; :mod:`mrisim.scanner.slice_physics` divides the signal
by it, so that water reconstructs to 1 whatever the profile.

- ``rectangular``: ``p = 1`` for ``|w| <= T/2``; ``P(f) = T sinc(T f)``. Zero
  outside the slab, so the slab signal of a prism has closed forms
  (:mod:`mrisim.phantom.shapes3d`).
- ``gaussian``: ``p = exp(-4 ln2 w^2 / T^2)`` (FWHM ``T``), the profile of a
  Gaussian RF pulse in the small-tip approximation;
  ``P(f) = T sqrt(pi / (4 ln 2)) exp(-pi^2 T^2 f^2 / (4 ln 2))``. Its support is
  taken as ``|w| <= 3 T`` when deciding whether a prism's end faces are far
  from the slab (``p(3T) = 1.5e-11``; the neglected integral is below 1e-12 of
  the total).
- ``windowed_sinc``: the small-tip profile of a Hann-windowed sinc pulse with
  time-bandwidth product ``TBW``: ``P(f) = T sinc(T f) cos^2(pi f / (2 f_max))``
  for ``|f| <= f_max = TBW / (2 T)`` and 0 beyond (the pulse is the profile's
  transform). ``p`` is a rectangle of width ``T`` with smooth edges and small
  ripples, and tails that never vanish, so the slab signal is always computed
  by quadrature along the slice normal in k-space.

The profiles are centred: the slab at position ``z0`` weights a point at
height ``z`` by ``p(z - z0)``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.polynomial.legendre import leggauss
from numpy.typing import ArrayLike, NDArray
from scipy.special import roots_legendre

__all__ = ["ProfileKind", "SliceProfile", "PROFILE_KINDS", "gauss_legendre"]

ProfileKind = Literal["rectangular", "gaussian", "windowed_sinc"]
PROFILE_KINDS: tuple[str, ...] = ("rectangular", "gaussian", "windowed_sinc")

_FOUR_LN2 = 4.0 * math.log(2.0)
#: The Gaussian's support for the end-face test, in FWHMs either side of the centre.
_GAUSSIAN_SUPPORT_FWHM = 3.0
#: The Gaussian's transform is below this fraction of P(0) outside ``nu_max``.
_GAUSSIAN_TAIL = 1e-16


#: Above this many nodes, scipy's O(n^2) root finder instead of numpy's O(n^3) eigensolver.
_LARGE_RULE = 400


@functools.lru_cache(maxsize=512)
def gauss_legendre(n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Gauss-Legendre nodes and weights on [-1, 1], cached.

    numpy's ``leggauss`` up to 400 nodes (an eigenproblem, cubic in ``n``),
    scipy's ``roots_legendre`` beyond.
    """
    x, w = leggauss(n) if n <= _LARGE_RULE else roots_legendre(n)
    x, w = np.array(x, dtype=np.float64), np.array(w, dtype=np.float64)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


@dataclass(frozen=True, kw_only=True)
class SliceProfile:
    """A slice profile of a given thickness (see the module docstring).

    Attributes
    ----------
    kind : {"rectangular", "gaussian", "windowed_sinc"}
    thickness_mm : float
        ``T``: the full width of the rectangle, the FWHM of the Gaussian, the
        width of the windowed sinc's rectangle.
    time_bandwidth : float
        ``TBW`` of the windowed sinc pulse (ignored by the other kinds).
    """

    kind: ProfileKind = "rectangular"
    thickness_mm: float = 5.0
    time_bandwidth: float = 4.0

    def __post_init__(self) -> None:
        if self.kind not in PROFILE_KINDS:
            raise ValueError(f"unknown slice profile {self.kind!r}; allowed: {PROFILE_KINDS}")
        if not (math.isfinite(self.thickness_mm) and self.thickness_mm > 0):
            raise ValueError(f"thickness_mm must be finite and > 0, got {self.thickness_mm!r}")
        if not (math.isfinite(self.time_bandwidth) and self.time_bandwidth > 0):
            raise ValueError(f"time_bandwidth must be finite and > 0, got {self.time_bandwidth!r}")

    @property
    def integral_mm(self) -> float:
        """``P(0) = integral of p``: the effective thickness (mm)."""
        return float(self.transform(np.zeros(1))[0])

    @property
    def support_half_mm(self) -> float:
        """Half-width beyond which ``p`` is taken as zero (``inf``: never)."""
        t = self.thickness_mm
        if self.kind == "rectangular":
            return t / 2.0
        if self.kind == "gaussian":
            return _GAUSSIAN_SUPPORT_FWHM * t
        return math.inf

    @property
    def nu_max(self) -> float:
        """Half-width (cycles/mm) of the k-space quadrature along the slice normal.

        ``P`` is zero beyond it (windowed sinc) or below 1e-16 of ``P(0)``
        (Gaussian). The rectangle's transform decays too slowly for that
        quadrature: ``inf``.
        """
        t = self.thickness_mm
        if self.kind == "gaussian":
            return math.sqrt(-math.log(_GAUSSIAN_TAIL) * _FOUR_LN2) / (math.pi * t)
        if self.kind == "windowed_sinc":
            return self.time_bandwidth / (2.0 * t)
        return math.inf

    def transform(self, f: ArrayLike) -> NDArray[np.float64]:
        """``P(f)``, real, at spatial frequencies ``f`` (cycles/mm), any shape."""
        f = np.asarray(f, dtype=np.float64)
        t = self.thickness_mm
        if self.kind == "rectangular":
            return t * np.sinc(t * f)
        if self.kind == "gaussian":
            return (
                t * math.sqrt(math.pi / _FOUR_LN2) * np.exp(-((math.pi * t * f) ** 2) / _FOUR_LN2)
            )
        f_max = self.nu_max
        window = np.where(np.abs(f) <= f_max, np.cos(np.pi * f / (2.0 * f_max)) ** 2, 0.0)
        return t * np.sinc(t * f) * window

    def weight(self, w_mm: ArrayLike) -> NDArray[np.float64]:
        """``p(w)`` at distances ``w`` (mm) from the slab's centre, any shape.

        The windowed sinc's ``p`` is the inverse transform of ``P``, computed
        by 400-node Gauss-Legendre quadrature over ``[-f_max, f_max]`` (for
        tests and figures; the simulation never evaluates it).
        """
        w = np.asarray(w_mm, dtype=np.float64)
        t = self.thickness_mm
        if self.kind == "rectangular":
            return (np.abs(w) <= t / 2.0).astype(np.float64)
        if self.kind == "gaussian":
            return np.exp(-_FOUR_LN2 * (w / t) ** 2)
        x, wts = gauss_legendre(400)
        f_max = self.nu_max
        f = f_max * x
        vals = self.transform(f)
        out = (wts * vals) @ np.cos(2.0 * np.pi * np.outer(f, w.ravel())) * f_max
        return out.reshape(w.shape)
