"""Analytic 3D ellipsoids: closed-form 3D k-space and slab signals by a 1D quadrature.

An ellipsoid is the set ``c + A v`` for ``|v| <= 1``, ``A = R diag(a, b, c)``
(``R`` a rotation: its columns are the directions of the semi-axes). With
``F(k) = integral f(r) exp(-i 2 pi k.r) dr`` (``docs/conventions.md``),
``kappa = A^T k`` and ``x = 2 pi |kappa|``::

    F(k) = rho |det A| exp(-i 2 pi k.c) 4 pi j1(x) / x,

``j1`` the spherical Bessel function (``(sin x - x cos x) / x^2``; the unit
ball's transform, ``4 pi / 3`` at ``k = 0``).

**The slab signal** (unit normal ``n``, centre ``z0`` along it, profile ``p``
of :mod:`mrisim.phantom.slice_profile`) is ``integral rho p(n.r - z0)
exp(-i 2 pi k.r) dr`` over the ellipsoid. In the unit ball's coordinates the
weight is ``p(h + |g| t)`` with ``g = A^T n``, ``h = n.c - z0`` and ``t`` the
coordinate along ``g / |g|``; the ball's section at ``t`` is a disk of radius
``r = sqrt(1 - t^2)``, whose 2D transform at the in-plane frequency ``q =
|kappa - (kappa.g_hat) g_hat|`` is ``pi r^2 jinc(2 pi q r)`` (``jinc(x) =
2 J1(x) / x``). So::

    signal(k) = rho |det A| exp(-i 2 pi k.c)
                * integral_{-1}^{1} p(h + |g| t) exp(-i 2 pi (kappa.g_hat) t)
                  pi r^2 jinc(2 pi q r) dt,

a 1D integral over the part of ``[-1, 1]`` where ``p`` is not zero (the slab
itself for a rectangular profile, ``|w| <= 3 T`` for a Gaussian one, all of it
for a windowed sinc). Its integrand is an entire function of ``t`` (``pi r^2
jinc(2 pi q r)`` is a power series in ``r^2 = 1 - t^2``) times the profile,
which is constant over the interval for a rectangle and smooth otherwise, so
Gauss-Legendre quadrature converges exponentially; the node count grows with
the phase the integrand turns through over the interval (``quadrature_scale``
multiplies it: the tests measure the convergence).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from scipy.spatial.transform import Rotation
from scipy.special import j1, spherical_jn

from mrisim.config import format_validation_error
from mrisim.errors import MrisimInputError
from mrisim.phantom.shapes2d import Box, FiniteMm, PositiveMm
from mrisim.phantom.slice_profile import SliceProfile, gauss_legendre
from mrisim.phantom.volume import named_slice_mm

__all__ = ["Ellipsoid", "EllipsoidPhantom", "parse_ellipsoid_phantom"]

_TWO_PI = 2.0 * math.pi
#: Complex entries handled at once by the slab quadrature (nodes x frequencies).
_CHUNK = 1 << 20


def _ball_transform(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``4 pi j1(x) / x``, the unit ball's transform at ``x = 2 pi |kappa|`` (4 pi / 3 at 0)."""
    out = np.full(x.shape, 4.0 * math.pi / 3.0)
    nz = x > 1e-6
    out[nz] = 4.0 * math.pi * spherical_jn(1, x[nz]) / x[nz]
    small = ~nz
    out[small] *= 1.0 - x[small] ** 2 / 10.0
    return out


def _jinc(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``2 J1(x) / x`` (1 at 0)."""
    out = np.ones(x.shape)
    nz = x > 1e-6
    out[nz] = 2.0 * j1(x[nz]) / x[nz]
    small = ~nz
    out[small] -= x[small] ** 2 / 8.0
    return out


@dataclass(frozen=True, kw_only=True)
class Ellipsoid:
    """A uniform ellipsoid (see the module docstring).

    Attributes
    ----------
    centre_mm : ndarray, shape (3,)
    semi_axes_mm : ndarray, shape (3,)
        Semi-axis lengths along the columns of ``rotation``.
    rotation : ndarray, shape (3, 3)
        A rotation; its columns are the semi-axes' directions.
    intensity : float
    label : str
    """

    centre_mm: NDArray[np.float64]
    semi_axes_mm: NDArray[np.float64]
    rotation: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    intensity: float = 1.0
    label: str = ""

    @property
    def matrix(self) -> NDArray[np.float64]:
        """``A = R diag(semi-axes)``: the unit ball to the ellipsoid (about its centre)."""
        return np.asarray(self.rotation) * np.asarray(self.semi_axes_mm)[None, :]

    @property
    def volume_mm3(self) -> float:
        """``4/3 pi a b c`` (mm^3)."""
        return 4.0 / 3.0 * math.pi * float(np.prod(self.semi_axes_mm))

    def half_extent_mm(self, direction: ArrayLike) -> float:
        """Half the ellipsoid's extent along a unit ``direction`` (``|A^T n|``, mm)."""
        return float(np.linalg.norm(self.matrix.T @ np.asarray(direction, dtype=np.float64)))

    def kspace(self, kx: ArrayLike, ky: ArrayLike, kz: ArrayLike) -> NDArray[np.complex128]:
        """Exact 3D transform at broadcastable frequencies (cycles/mm); intensity x mm^3."""
        kx, ky, kz = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (kx, ky, kz)))
        k = np.stack([kx.ravel(), ky.ravel(), kz.ravel()])
        kappa = self.matrix.T @ k
        x = _TWO_PI * np.linalg.norm(kappa, axis=0)
        phase = np.exp(-1j * _TWO_PI * (np.asarray(self.centre_mm) @ k))
        det = float(np.prod(self.semi_axes_mm))
        return (self.intensity * det * phase * _ball_transform(x)).reshape(kx.shape)

    def density(self, x_mm: ArrayLike, y_mm: ArrayLike, z_mm: ArrayLike) -> NDArray[np.float64]:
        """``intensity`` inside (boundary included), 0 outside; broadcastable point arrays."""
        x, y, z = np.broadcast_arrays(
            *(np.asarray(v, dtype=np.float64) for v in (x_mm, y_mm, z_mm))
        )
        r = np.stack([x, y, z], axis=-1) - np.asarray(self.centre_mm)
        v = (r @ np.asarray(self.rotation)) / np.asarray(self.semi_axes_mm)
        return np.where(np.sum(v * v, axis=-1) <= 1.0, self.intensity, 0.0)

    def slab_transform(
        self,
        k: NDArray[np.float64],
        normal: ArrayLike,
        z0_mm: float,
        profile: SliceProfile,
        *,
        quadrature_scale: float = 1.0,
    ) -> NDArray[np.complex128]:
        """``integral rho p(n.r - z0) exp(-i 2 pi k.r) dr`` over the ellipsoid, ``k`` (3, n).

        Gauss-Legendre quadrature along the slab normal in the unit ball's
        coordinates (module docstring); ``quadrature_scale`` multiplies the
        node count.
        """
        k = np.asarray(k, dtype=np.float64).reshape(3, -1)
        out = np.zeros(k.shape[1], dtype=np.complex128)
        n = np.asarray(normal, dtype=np.float64)
        a = self.matrix
        g = a.T @ n
        gamma = float(np.linalg.norm(g))
        g_hat = g / gamma
        h = float(n @ self.centre_mm) - z0_mm
        support = profile.support_half_mm
        lo = max(-1.0, (-support - h) / gamma)
        hi = min(1.0, (support - h) / gamma)
        if not lo < hi or k.shape[1] == 0:
            return out
        kappa = a.T @ k
        k_t = g_hat @ kappa
        q = np.sqrt(np.maximum(np.sum(kappa * kappa, axis=0) - k_t**2, 0.0))
        nodes = _node_count(
            lo, hi, float(np.max(np.abs(k_t))), float(np.max(q)), gamma, profile, quadrature_scale
        )
        x, w = gauss_legendre(nodes)
        t = 0.5 * (hi - lo) * x + 0.5 * (hi + lo)
        r = np.sqrt(np.maximum(1.0 - t * t, 0.0))
        weights = 0.5 * (hi - lo) * w * profile.weight(h + gamma * t) * math.pi * r * r
        step = max(1, _CHUNK // nodes)
        for start in range(0, k.shape[1], step):
            sl = slice(start, start + step)
            disk = _jinc(_TWO_PI * np.outer(r, q[sl]))
            wave = np.exp(-1j * _TWO_PI * np.outer(t, k_t[sl]))
            out[sl] = weights @ (disk * wave)
        phase = np.exp(-1j * _TWO_PI * (np.asarray(self.centre_mm) @ k))
        det = float(np.prod(self.semi_axes_mm))
        return self.intensity * det * phase * out


def _node_count(
    lo: float,
    hi: float,
    k_t_max: float,
    q_max: float,
    gamma: float,
    profile: SliceProfile,
    scale: float,
) -> int:
    """Gauss-Legendre nodes for the slab integral over ``[lo, hi]`` (module docstring).

    The phases the integrand turns through over the interval: the plane wave's
    ``2 pi k_t (hi - lo)``, the disk's ``2 pi q sqrt(range of r^2)`` (``r^2``
    is the variable its series is in) and the profile's ``2 pi nu_max |g| (hi -
    lo)`` (zero for a rectangle, which is constant on the interval).
    """
    s = 1.0 - np.array([lo, hi, 0.0 if lo < 0.0 < hi else lo]) ** 2
    s_range = float(np.max(s) - np.min(s))
    nu = profile.nu_max if math.isfinite(profile.nu_max) else 0.0
    phase = _TWO_PI * (k_t_max * (hi - lo) + q_max * math.sqrt(s_range) + nu * gamma * (hi - lo))
    return int(math.ceil(scale * (12 + 0.6 * phase)))


@dataclass(frozen=True)
class EllipsoidPhantom:
    """A named sum of ellipsoids with exact 3D k-space and quadrature slab signals.

    Attributes
    ----------
    name : str
    ellipsoids : tuple of Ellipsoid
        Intensities add where ellipsoids overlap.
    regions : dict of str to (xmin_mm, xmax_mm, ymin_mm, ymax_mm)
        Named display boxes in the slice plane.
    slices : dict of str to float
        Named slice positions z (mm) of the slab centre at the reference pose.
    description : str
    """

    name: str
    ellipsoids: tuple[Ellipsoid, ...]
    regions: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)
    slices: dict[str, float] = field(default_factory=dict)
    description: str = ""

    #: Marks a 3D phantom.
    dimensions = 3
    #: An anatomical phantom: score inside the gold standard's object support.
    score_mask = "object"

    def kspace(self, kx: ArrayLike, ky: ArrayLike, kz: ArrayLike) -> NDArray[np.complex128]:
        """Exact 3D Fourier transform at broadcastable frequencies (cycles/mm)."""
        shape = np.broadcast_shapes(np.shape(kx), np.shape(ky), np.shape(kz))
        total = np.zeros(shape, dtype=np.complex128)
        for e in self.ellipsoids:
            total += e.kspace(kx, ky, kz)
        return total

    def density(self, x_mm: ArrayLike, y_mm: ArrayLike, z_mm: ArrayLike) -> NDArray[np.float64]:
        """The density at points (mm), broadcastable shapes."""
        shape = np.broadcast_shapes(np.shape(x_mm), np.shape(y_mm), np.shape(z_mm))
        total = np.zeros(shape, dtype=np.float64)
        for e in self.ellipsoids:
            total += e.density(x_mm, y_mm, z_mm)
        return total

    @property
    def z_range_mm(self) -> tuple[float, float]:
        """Smallest and largest z of the phantom at the reference pose (mm)."""
        ends = [
            (float(e.centre_mm[2]) - e.half_extent_mm((0, 0, 1)),
             float(e.centre_mm[2]) + e.half_extent_mm((0, 0, 1)))
            for e in self.ellipsoids
        ]  # fmt: skip
        return min(lo for lo, _ in ends), max(hi for _, hi in ends)

    def slab_signal(
        self,
        k: NDArray[np.float64],
        normal: ArrayLike,
        z0_mm: float,
        profile: SliceProfile,
        *,
        quadrature_scale: float = 1.0,
    ) -> NDArray[np.complex128]:
        """``integral rho(u) p(normal.u - z0) exp(-i 2 pi k.u) du``, ``k`` (3, n) cycles/mm.

        The interface of :meth:`mrisim.phantom.phantom3d.Phantom3D.slab_signal`.
        """
        k = np.asarray(k, dtype=np.float64).reshape(3, -1)
        total = np.zeros(k.shape[1], dtype=np.complex128)
        for e in self.ellipsoids:
            total += e.slab_transform(k, normal, z0_mm, profile, quadrature_scale=quadrature_scale)
        return total

    def slice_position_mm(self, position: str | float) -> float:
        """The z (mm) of a named slice, or ``position`` itself if it is a number."""
        return named_slice_mm(self.slices, position)


# --------------------------------------------------------------------------------------
# File format
# --------------------------------------------------------------------------------------


class _EllipsoidEntry(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    label: str = ""
    centre: tuple[FiniteMm, FiniteMm, FiniteMm] = (0.0, 0.0, 0.0)
    semi_axes: tuple[PositiveMm, PositiveMm, PositiveMm]
    rotation_deg: tuple[FiniteMm, FiniteMm, FiniteMm] = (0.0, 0.0, 0.0)
    intensity: FiniteMm

    def to_ellipsoid(self, scale_mm: float) -> Ellipsoid:
        return Ellipsoid(
            centre_mm=scale_mm * np.asarray(self.centre, dtype=np.float64),
            semi_axes_mm=scale_mm * np.asarray(self.semi_axes, dtype=np.float64),
            rotation=Rotation.from_euler("xyz", self.rotation_deg, degrees=True).as_matrix(),
            intensity=float(self.intensity),
            label=self.label,
        )


class _EllipsoidFile(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str | None = None
    dimensions: Literal[3]
    kind: Literal["ellipsoids"]
    description: str = ""
    scale_mm: PositiveMm = 1.0
    regions: dict[str, Box] = Field(default_factory=dict)
    slices: dict[str, FiniteMm] = Field(default_factory=dict)
    ellipsoids: list[_EllipsoidEntry] = Field(min_length=1)


def parse_ellipsoid_phantom(raw: Mapping[str, Any], path: Path) -> EllipsoidPhantom:
    """Validate an ellipsoid phantom file's mapping (``kind: ellipsoids``).

    Format (``phantoms/shepp_logan3d.yaml``; unknown keys are errors)::

        name: shepp_logan3d          # optional, default: the file's stem
        dimensions: 3
        kind: ellipsoids
        scale_mm: 100.0              # mm per unit of centre and semi_axes (default 1)
        slices: {slice1: -25.0}      # named slice positions z (mm, not scaled)
        regions: {}                  # named display boxes (mm, not scaled)
        ellipsoids:
          - label: skull             # optional
            centre: [0, 0, 0]
            semi_axes: [0.69, 0.92, 0.9]
            rotation_deg: [0, 0, 0]  # extrinsic x-y-z Euler angles (R = Rz Ry Rx)
            intensity: 2.0

    Raises
    ------
    MrisimInputError
        One line naming the file, the field and what is allowed.
    """
    try:
        spec = _EllipsoidFile.model_validate(dict(raw))
    except ValidationError as exc:
        message = format_validation_error(exc, str(path), first_only=True, show_input=True)
        raise MrisimInputError(message) from None
    return EllipsoidPhantom(
        name=spec.name or path.stem,
        ellipsoids=tuple(e.to_ellipsoid(spec.scale_mm) for e in spec.ellipsoids),
        regions={k: tuple(float(x) for x in v) for k, v in spec.regions.items()},
        slices={k: float(v) for k, v in spec.slices.items()},
        description=spec.description,
    )
