"""Analytic 3D prisms: exact 3D Fourier transforms and exact slab-selective signals.

A prism is a 2D cross-section ``S`` (a disk, rectangle, convex polygon or disk
array of :mod:`mrisim.phantom.shapes2d`, in local coordinates ``v = (v1, v2)``)
extruded over ``|t| <= L/2`` along a local axis and placed by a matrix ``M``
(columns: the local ``v1``, ``v2`` and axis directions) and a centre ``c``: it
is the set ``c + M (v1, v2, t)``. Cylinders, boxes, wedges (triangular or
trapezoidal prisms) and hole arrays are prisms. With ``F(k) = integral f(r)
exp(-i 2 pi k.r) dr`` (``docs/conventions.md``) and ``kappa = M^T k``::

    F(k) = |det M| exp(-i 2 pi k.c) S(kappa_1, kappa_2) L sinc(L kappa_3),

``S`` the cross-section's closed-form 2D transform and ``sinc`` numpy's
normalised sinc. ``M`` may be any invertible matrix (a prism under a 3D affine
map); the phantom files use rotations.

**The slab signal.** A slab with unit normal ``n``, centre ``z0`` along ``n``
and profile ``p`` (:mod:`mrisim.phantom.slice_profile`) weights a point ``r`` by
``p(n.r - z0)``. The slab signal of a prism at ``k`` is ``integral over the
prism of p(n.r - z0) exp(-i 2 pi k.r) dr``. With ``g = M^T n``,
``h = n.c - z0`` and ``b(v) = h + g12.v`` (the height of the point ``v`` of
the cross-section's plane above the slab centre)::

    signal(k) = |det M| exp(-i 2 pi k.c) integral_S exp(-i 2 pi kappa12.v) D(b(v)) dv,
    D(b) = integral_{-L/2}^{L/2} p(b + g3 t) exp(-i 2 pi kappa3 t) dt.

How it is evaluated:

1. **Closed form, any profile with compact support** (half-width ``W/2``):
   when the whole slab support lies between the two end faces over all of
   ``S`` (``g3 L / 2 >= W/2 + |b|`` for every ``b`` of ``S``), ``D(b) =
   P(f) exp(i 2 pi f b) / g3`` with ``f = kappa3 / g3``, so::

       signal = |det M| exp(-i 2 pi k.c) P(f) exp(i 2 pi f h) S(kappa12 - f g12) / g3.

   This is the common case (a z-cylinder or z-box through the slab, a ramp
   cut in its middle). A prism entirely outside the slab support gives 0.

2. **Rectangular profile, exact by regimes.** ``D`` takes one of four forms
   according to which limits the ``t``-interval ``[-L/2, L/2] ∩ {|b + g3 t|
   <= T/2}``: both end faces (``L sinc(L kappa3)``), both slab faces
   (``P(f) exp(i 2 pi f b) / g3``), or one of each (``(exp(..) -
   exp(i 2 pi f b) ..) / (i 2 pi kappa3)``). Each is ``A + B exp(i 2 pi f b)``,
   so a regime contributes ``A S_r(kappa12) + B exp(i 2 pi f h)
   S_r(kappa12 - f g12)`` with ``S_r`` the transform of the part of ``S`` in
   the regime's strip: a clipped convex polygon (closed form), or a whole
   disk (a disk array's disks are sorted into regimes one by one). What has
   no closed form is computed by Gauss-Legendre quadrature across ``S``
   (below): a disk cut by a regime boundary (its main end-face or slab-face
   regime is taken in closed form over the whole disk, and ``D - D_main`` by
   quadrature over the rest only: for the water cylinder tilted until its end
   face reaches the slab, a thin segment at the rim), and the k-points where
   the mixed form's division by ``kappa3`` loses digits (``|kappa3| Lambda <
   1e-4``, ``Lambda = min(L, T / g3)``). A prism whose axis lies in the slab
   plane (``g3 L < 1e-13 T``) has only the first form.

3. **Smooth profiles (Gaussian, windowed sinc) otherwise**: quadrature along
   the slice normal in k-space, ``signal(k) = integral P(nu) exp(-i 2 pi nu
   z0) F(k - nu n) d nu`` over ``|nu| <= nu_max`` (where ``P`` vanishes or is
   below 1e-16 of ``P(0)``), Gauss-Legendre with ``n_nu = 12 + ceil(2 pi
   nu_max Z)`` nodes, ``Z`` the largest distance of the prism from the slab
   centre along ``n``.

**Quadrature across the cross-section** (case 2): ``integral over S (or a
strip of it) of exp(-i 2 pi kappa12.v) D(b(v)) dv`` is written along ``s =
g_hat.v`` (``g_hat = g12 / |g12|``) and ``u`` perpendicular to it: the inner
integral over the chord of ``S`` at ``s`` is closed form (``2 a sinc(2 q_u a)``
for a disk chord of half-length ``a``, ``(u2 - u1) sinc(q_u (u2 - u1))
exp(-i pi q_u (u1 + u2))`` for a polygon's), ``D`` is evaluated in the same
cancellation-free form, and the outer integral is Gauss-Legendre on each piece
between the kinks (polygon vertices and the four heights where ``D`` changes
form), with ``s = s_c + R sin(theta)`` across a disk to remove the chord's
square-root end points. Nodes per piece: ``8 + ceil(Phi)``, ``Phi`` the
largest phase change of the integrand across the piece
(``2 pi |q| x`` the piece's extent in the plane, plus ``2 pi |kappa3|`` x the
change of the ``t``-interval). The measured convergence is in
``benchmarks/bench_slice.py`` and ``docs/benchmarks.md``.

Prisms sharing their matrix and centre (a resolution insert's block and hole
arrays) are evaluated as one :class:`PrismGroup`, which shares the geometry
and sums the clear members' closed forms in one 2D transform.

Written by hand because no library offers exact transforms of prisms or their
slab-weighted integrals; the 2D transforms are those of :mod:`mrisim.phantom.shapes2d`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial.legendre import leggauss
from numpy.typing import ArrayLike, NDArray

from mrisim.phantom.shapes2d import Disk, DiskArray, Polygon, Rectangle, kspace_sum
from mrisim.phantom.slice_profile import SliceProfile

__all__ = ["Section", "Prism", "PrismGroup", "QUADRATURE_BASE_NODES"]

Section = Disk | Rectangle | Polygon | DiskArray

_TWO_PI = 2.0 * math.pi
#: Gauss-Legendre nodes per piece before the phase term of the node rule.
QUADRATURE_BASE_NODES = 8
#: Below this, ``|kappa3| Lambda``, the mixed regimes are integrated by quadrature.
_MIXED_CONDITION = 1e-4
#: An axis with ``g3 L < _PARALLEL * T`` is taken as parallel to the slab.
_PARALLEL = 1e-13
#: Largest number of (node x k-point) products evaluated at once.
_CHUNK = 1 << 21


@dataclass(frozen=True)
class _Geometry:
    """A prism's placement relative to one slab, and ``k`` in its local frame."""

    kappa: NDArray[np.float64]  # (3, n) local k
    g: NDArray[np.float64]  # (3,) slab normal in local coordinates (M^T n)
    h: float  # height of the local origin above the slab centre
    phase: NDArray[np.complex128] | complex  # |det M| exp(-i 2 pi k.c)
    b_min: float  # lowest height of the cross-section's plane over S (h + min g12.v)
    b_max: float  # highest


# ----------------------------------------------------------------------------- sections


@dataclass(frozen=True)
class _Outline:
    """What the slab computations need of a cross-section, computed once per prism.

    Either ``vertices`` (a convex polygon, counter-clockwise) or ``centres``
    and ``radius`` (the disks of a disk or disk array).
    """

    vertices: NDArray[np.float64] | None
    centres: NDArray[np.float64]
    radius: float

    @classmethod
    def of(cls, section: Section) -> _Outline:
        if isinstance(section, Rectangle):
            return cls(np.asarray(section.vertices_mm, dtype=np.float64), np.zeros((0, 2)), 0.0)
        if isinstance(section, Polygon):
            return cls(np.asarray(section.vertices_mm, dtype=np.float64), np.zeros((0, 2)), 0.0)
        if isinstance(section, Disk):
            centres = np.asarray([section.centre_mm], dtype=np.float64)
        else:
            centres = np.asarray(section.centres_mm, dtype=np.float64)
        return cls(None, centres, float(section.radius_mm))

    def support(self, d: NDArray) -> float:
        """``max over S of d.v`` (the support function)."""
        if self.vertices is not None:
            return float(np.max(self.vertices @ d))
        return float(np.max(self.centres @ d) + self.radius * math.hypot(d[0], d[1]))


def _clip_half_plane(verts: NDArray[np.float64], d: NDArray, c: float) -> NDArray[np.float64]:
    """The part ``d.v <= c`` of a convex polygon (Sutherland-Hodgman), shape (m, 2)."""
    if len(verts) == 0:
        return verts
    s = verts @ d - c
    out: list[NDArray] = []
    for i in range(len(verts)):
        j = (i + 1) % len(verts)
        if s[i] <= 0:
            out.append(verts[i])
        if (s[i] < 0 < s[j]) or (s[j] < 0 < s[i]):
            w = s[i] / (s[i] - s[j])
            out.append(verts[i] + w * (verts[j] - verts[i]))
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def _clip_strip(verts: NDArray, g_hat: NDArray, s0: float, s1: float) -> NDArray[np.float64]:
    """The part ``s0 <= g_hat.v <= s1`` of a convex polygon."""
    part = _clip_half_plane(verts, g_hat, s1)
    return _clip_half_plane(part, -g_hat, -s0)


def _polygon_transform(verts: NDArray, q1: NDArray, q2: NDArray) -> NDArray[np.complex128]:
    """Exact 2D transform of a convex polygon (0 if degenerate).

    The transform at ``q = 0`` exactly (the k-space centre) is the area; the
    other points go to :class:`mrisim.phantom.shapes2d.Polygon`, whose series near
    ``q = 0`` is costly to set up for a single point.
    """
    out = np.zeros(q1.shape, dtype=np.complex128)
    if len(verts) < 3:
        return out
    x, y = verts[:, 0], verts[:, 1]
    area = 0.5 * abs(float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))
    scale = max(float(np.ptp(x)), float(np.ptp(y)), 1e-300)
    if area <= 1e-14 * scale * scale:
        return out
    centre = (q1 == 0.0) & (q2 == 0.0)
    out[centre] = area
    rest = ~centre
    if np.any(rest):
        poly = Polygon(vertices_mm=tuple(map(tuple, verts)), intensity=1.0)
        out[rest] = poly.kspace(q1[rest], q2[rest])
    return out


def _disk_transform(radius: float, q1: NDArray, q2: NDArray) -> NDArray[np.complex128]:
    """Unit disk transform centred at the origin (via :class:`mrisim.phantom.shapes2d.Disk`)."""
    return Disk(radius_mm=radius, intensity=1.0).kspace(q1, q2)


def _disk_subset_transform(
    centres: NDArray, radius: float, q1: NDArray, q2: NDArray
) -> NDArray[np.complex128]:
    """Transform of equal disks at ``centres`` (m, 2): one disk's transform times the phases."""
    return _disk_transform(radius, q1, q2) * _centre_phases(centres, q1, q2).sum(axis=0)


def _centre_phases(centres: NDArray, q1: NDArray, q2: NDArray) -> NDArray[np.complex128]:
    """``exp(-i 2 pi q.o_j)`` for each disk centre, shape (m, n)."""
    return np.exp(-1j * _TWO_PI * (np.outer(centres[:, 0], q1) + np.outer(centres[:, 1], q2)))


# ----------------------------------------------------------------------------- quadrature


def _weighted_sum(w: NDArray, values: NDArray) -> NDArray[np.complex128]:
    """``sum_i w_i values[i]`` over the first axis, without BLAS.

    A BLAS matrix-vector product of a real vector with a complex matrix costs
    ten times this elementwise sum here (a conversion, and threads that wait
    for cores on a shared machine), and its summation order can vary between
    runs; this one is fixed.
    """
    return (w[:, None] * values).sum(axis=0)


@functools.lru_cache(maxsize=512)
def _gauss_legendre(n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Gauss-Legendre nodes and weights on [-1, 1] (cached: numpy solves an eigenproblem)."""
    x, w = leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def _nodes(
    a: float, b: float, phase_change: float, scale: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Gauss-Legendre nodes and weights on [a, b] with the module's node rule."""
    n = int(math.ceil(scale * (QUADRATURE_BASE_NODES + math.ceil(phase_change))))
    x, w = _gauss_legendre(max(n, 2))
    half = 0.5 * (b - a)
    return 0.5 * (a + b) + half * x, half * w


def _sorted_breaks(breaks: list[float], lo: float, hi: float) -> list[float]:
    inner = sorted({float(x) for x in breaks if lo < x < hi})
    return [lo, *inner, hi]


def _chord_quadrature(
    outline: _Outline,
    g_hat: NDArray,
    q1: NDArray,
    q2: NDArray,
    weight: Callable[[NDArray], NDArray],
    weight_change: Callable[[float, float], float],
    breaks: list[float],
    *,
    disks: NDArray | None = None,
    s_range: tuple[float, float] = (-math.inf, math.inf),
    skip: tuple[float, float] = (math.inf, -math.inf),
    scale: float = 1.0,
) -> NDArray[np.complex128]:
    """``integral over S of exp(-i 2 pi q.v) weight(g_hat.v) dv`` by Gauss-Legendre along ``s``.

    Parameters
    ----------
    outline : _Outline
        The cross-section.
    g_hat : ndarray, shape (2,)
        Unit direction of ``s = g_hat.v``.
    q1, q2 : ndarray, shape (n,)
        Frequencies (cycles/mm), one per k-point.
    weight : callable
        ``weight(s)`` for node positions ``s`` (m,), returns (m, n).
    weight_change : callable
        ``weight_change(s_a, s_b)``: bound on the phase change (rad) of
        ``weight`` between ``s_a`` and ``s_b``, for the node rule.
    breaks : list of float
        Values of ``s`` where ``weight`` has a kink.
    disks : ndarray of int, optional
        For a round section, the disks to integrate over (default all).
    s_range : (float, float)
        For a polygon, integrate over the part with ``s`` in this range only.
    skip : (float, float)
        For a round section, leave out the pieces (between breaks) whose
        middle lies in this range of ``s``, where the caller knows the weight
        is zero.
    scale : float
        Multiplies every piece's node count.
    """
    t_hat = np.array([-g_hat[1], g_hat[0]])
    qs = q1 * g_hat[0] + q2 * g_hat[1]
    qt = q1 * t_hat[0] + q2 * t_hat[1]
    qmax = float(np.max(np.hypot(q1, q2))) if q1.size else 0.0
    if outline.vertices is not None:
        return _polygon_quadrature(outline.vertices, g_hat, t_hat, qs, qt, qmax, weight,
                                   weight_change, breaks, s_range, scale)  # fmt: skip
    centres = outline.centres if disks is None else outline.centres[disks]
    radius = outline.radius
    s_nodes, w_nodes, half_nodes, tc_nodes = [], [], [], []
    for o in centres:
        sc, tc = float(o @ g_hat), float(o @ t_hat)
        th_breaks = [math.asin(max(-1.0, min(1.0, (x - sc) / radius))) for x in breaks]
        pts = _sorted_breaks(th_breaks, -0.5 * math.pi, 0.5 * math.pi)
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            if skip[0] <= sc + radius * math.sin(0.5 * (a + b)) <= skip[1]:
                continue  # the weight vanishes there
            change = weight_change(sc + radius * math.sin(a), sc + radius * math.sin(b))
            th, w = _nodes(a, b, _TWO_PI * qmax * radius * (b - a) + change, scale)
            s_nodes.append(sc + radius * np.sin(th))
            half_nodes.append(radius * np.cos(th))
            w_nodes.append(w * radius * np.cos(th))
            tc_nodes.append(np.full(th.shape, tc))
    if not s_nodes:
        return np.zeros(q1.shape, dtype=np.complex128)
    s, w = np.concatenate(s_nodes), np.concatenate(w_nodes)
    half, tc = np.concatenate(half_nodes), np.concatenate(tc_nodes)
    out = np.zeros(q1.shape, dtype=np.complex128)
    step = max(1, _CHUNK // max(q1.size, 1))
    for start in range(0, s.size, step):
        sl = slice(start, start + step)
        chord = (2.0 * half[sl])[:, None] * np.sinc(2.0 * np.outer(half[sl], qt))
        phase = np.exp(-1j * _TWO_PI * (np.outer(s[sl], qs) + np.outer(tc[sl], qt)))
        out += _weighted_sum(w[sl], phase * chord * weight(s[sl]))
    return out


def _polygon_quadrature(
    verts: NDArray,
    g_hat: NDArray,
    t_hat: NDArray,
    qs: NDArray,
    qt: NDArray,
    qmax: float,
    weight: Callable[[NDArray], NDArray],
    weight_change: Callable[[float, float], float],
    breaks: list[float],
    s_range: tuple[float, float],
    scale: float,
) -> NDArray[np.complex128]:
    """The polygon case of :func:`_chord_quadrature`: pieces between vertices and kinks."""
    sv, tv = verts @ g_hat, verts @ t_hat
    lo, hi = max(float(sv.min()), s_range[0]), min(float(sv.max()), s_range[1])
    out = np.zeros(qs.shape, dtype=np.complex128)
    if hi <= lo:
        return out
    edges = np.stack([np.arange(len(sv)), (np.arange(len(sv)) + 1) % len(sv)], axis=1)
    pts = _sorted_breaks([*sv.tolist(), *breaks], lo, hi)
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        ends = np.array([a + 1e-12 * (b - a), b - 1e-12 * (b - a)])
        t_lo_e, t_hi_e = _polygon_chord(sv, tv, edges, ends)
        extent = (b - a) + max(abs(t_lo_e[1] - t_lo_e[0]), abs(t_hi_e[1] - t_hi_e[0]))
        s, w = _nodes(a, b, _TWO_PI * qmax * extent + weight_change(a, b), scale)
        t_lo, t_hi = _polygon_chord(sv, tv, edges, s)
        width = np.maximum(t_hi - t_lo, 0.0)[:, None]
        chord = width * np.sinc(qt * width) * np.exp(-1j * np.pi * qt * (t_lo + t_hi)[:, None])
        out += _weighted_sum(w, np.exp(-1j * _TWO_PI * np.outer(s, qs)) * chord * weight(s))
    return out


def _polygon_chord(
    sv: NDArray, tv: NDArray, edges: NDArray, s: NDArray
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Lower and upper ``t`` of a convex polygon's chord at each ``s`` (m,)."""
    s0, s1 = sv[edges[:, 0]][:, None], sv[edges[:, 1]][:, None]
    t0, t1 = tv[edges[:, 0]][:, None], tv[edges[:, 1]][:, None]
    ds = s1 - s0
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (s[None, :] - s0) / ds
    valid = (ds != 0) & (u >= 0) & (u <= 1)
    t = t0 + u * (t1 - t0)
    t_lo = np.where(valid, t, np.inf).min(axis=0)
    t_hi = np.where(valid, t, -np.inf).max(axis=0)
    bad = ~np.isfinite(t_lo)
    t_lo[bad], t_hi[bad] = 0.0, 0.0
    return t_lo, t_hi


# ----------------------------------------------------------------------------- the prism


@dataclass(frozen=True, kw_only=True)
class Prism:
    """A cross-section extruded along a local axis and placed in 3D (module docstring).

    Attributes
    ----------
    section : Disk, Rectangle, Polygon or DiskArray
        The cross-section in local coordinates ``(v1, v2)`` (stored with
        intensity 1; polygons must be convex).
    length_mm : float
        Extent ``L`` along the local axis, centred on the local origin.
    centre_mm : ndarray, shape (3,)
        Position ``c`` of the local origin.
    matrix : ndarray, shape (3, 3)
        ``M``: columns are the local ``v1``, ``v2`` and axis directions in the
        phantom's frame (a rotation in the phantom files).
    intensity : float
    label : str
    """

    section: Section
    length_mm: float
    centre_mm: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    matrix: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    intensity: float = 1.0
    label: str = ""

    def __post_init__(self) -> None:
        c = np.array(self.centre_mm, dtype=np.float64).reshape(3)
        m = np.array(self.matrix, dtype=np.float64).reshape(3, 3)
        det = float(np.linalg.det(m))
        if not (np.all(np.isfinite(m)) and abs(det) > 1e-12):
            raise ValueError(f"prism matrix must be finite and invertible (det {det:.3g})")
        if not (math.isfinite(self.length_mm) and self.length_mm > 0):
            raise ValueError(f"length_mm must be finite and > 0, got {self.length_mm!r}")
        c.setflags(write=False)
        m.setflags(write=False)
        if self.section.intensity != 1.0:
            object.__setattr__(self, "section", dataclasses.replace(self.section, intensity=1.0))
        object.__setattr__(self, "centre_mm", c)
        object.__setattr__(self, "matrix", m)
        object.__setattr__(self, "_det", abs(det))
        object.__setattr__(self, "_m_inv", np.linalg.inv(m))
        object.__setattr__(self, "_m_t", np.ascontiguousarray(m.T))
        object.__setattr__(self, "_outline", _Outline.of(self.section))
        object.__setattr__(self, "_group", PrismGroup((self,)))

    # ------------------------------------------------------------------ density and 3D transform

    def kspace(self, kx: ArrayLike, ky: ArrayLike, kz: ArrayLike) -> NDArray[np.complex128]:
        """Exact 3D Fourier transform times the intensity (cycles/mm in, any shapes)."""
        kx, ky, kz = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (kx, ky, kz)))
        k = np.stack([kx.ravel(), ky.ravel(), kz.ravel()])
        kappa = self.matrix.T @ k
        phase = self._det * np.exp(-1j * _TWO_PI * (self.centre_mm @ k))
        lateral = self.section.kspace(kappa[0], kappa[1])
        length = self.length_mm * np.sinc(self.length_mm * kappa[2])
        return (self.intensity * phase * lateral * length).reshape(kx.shape)

    def contains(self, x_mm: ArrayLike, y_mm: ArrayLike, z_mm: ArrayLike) -> NDArray[np.bool_]:
        """True where the point lies inside the prism."""
        x, y, z = np.broadcast_arrays(
            *(np.asarray(a, dtype=np.float64) for a in (x_mm, y_mm, z_mm))
        )
        r = np.stack([x.ravel(), y.ravel(), z.ravel()]) - self.centre_mm[:, None]
        local = self._m_inv @ r
        inside = (np.abs(local[2]) <= self.length_mm / 2) & np.asarray(
            self.section.contains(local[0], local[1]), dtype=bool
        ).ravel()
        return inside.reshape(x.shape)

    def density(self, x_mm: ArrayLike, y_mm: ArrayLike, z_mm: ArrayLike) -> NDArray[np.float64]:
        """The prism's contribution to the density: its intensity where inside, else 0."""
        return self.intensity * self.contains(x_mm, y_mm, z_mm).astype(np.float64)

    def height_range(self, normal: ArrayLike) -> tuple[float, float]:
        """Smallest and largest ``normal.r`` over the prism."""
        n = np.asarray(normal, dtype=np.float64)
        g = self._m_t @ n
        hc = float(n @ self.centre_mm)
        ext = abs(g[2]) * self.length_mm / 2
        return hc - self._outline.support(-g[:2]) - ext, hc + self._outline.support(g[:2]) + ext

    # ------------------------------------------------------------------ slab signal

    def slab_transform(
        self,
        k: NDArray[np.float64],
        normal: ArrayLike,
        z0_mm: float,
        profile: SliceProfile,
        *,
        quadrature_scale: float = 1.0,
    ) -> NDArray[np.complex128]:
        """The slab signal of the prism times its intensity (module docstring).

        Parameters
        ----------
        k : ndarray, shape (3, n)
            Spatial frequencies (cycles/mm) in the phantom's frame.
        normal : array_like, shape (3,)
            Unit normal ``n`` of the slab in the phantom's frame.
        z0_mm : float
            Slab centre along ``n``: points with ``n.r = z0`` have weight ``p(0)``.
        profile : SliceProfile
        quadrature_scale : float, keyword-only
            Multiplies every quadrature's node count (convergence studies).

        Returns
        -------
        ndarray of complex128, shape (n,)
        """
        return self._group.slab_transform(
            k, normal, z0_mm, profile, quadrature_scale=quadrature_scale
        )

    def _section_ft(self, q1: NDArray, q2: NDArray) -> NDArray[np.complex128]:
        return self.section.kspace(q1, q2)

    # ------------------------------------------------------------------ rectangular regimes

    def _rect_regimes(self, geo: _Geometry, t_mm: float, scale: float) -> NDArray[np.complex128]:
        """Exact slab signal for the rectangular profile by regimes (module docstring, case 2)."""
        length, half = self.length_mm, t_mm / 2
        g12 = geo.g[:2]
        g3 = float(geo.g[2])
        k1, k2, k3 = geo.kappa[0], geo.kappa[1], geo.kappa[2]
        if g3 < 0:
            g3, k3 = -g3, -k3
        if g3 * length < _PARALLEL * t_mm:
            g3 = 0.0
        e = g3 * length / 2
        f = k3 / g3 if g3 > 0 else np.zeros_like(k3)
        regimes = [r for r in _regimes(half, e) if r[1] > r[0]]
        b_min, b_max = geo.b_min, geo.b_max
        gn = math.hypot(g12[0], g12[1])
        g_hat = g12 / gn if gn > 0 else np.array([1.0, 0.0])
        kinks_s = (
            [(b - geo.h) / gn for b in (-half - e, e - half, half - e, half + e)] if gn else []
        )
        every = np.arange(k3.size)
        if g3 > 0:
            bad = np.abs(k3) * min(length, t_mm / g3) < _MIXED_CONDITION
        else:
            bad = np.zeros(k3.shape, dtype=bool)
        good, bad = np.nonzero(~bad)[0], np.nonzero(bad)[0]

        def terms(kind: str, transform: Callable, idx: NDArray | None) -> NDArray:
            sel = every if idx is None else idx
            return _regime_terms(
                kind, transform, k1[sel], k2[sel], k3[sel], f[sel], g12, g3, geo.h, length, t_mm
            )

        def quadrature(
            idx: NDArray | None, *, minus: str | None = None, **where: object
        ) -> NDArray:
            """Quadrature of ``D`` (minus the closed-form ``D`` of regime ``minus``) at ``idx``."""
            sel = every if idx is None else idx
            k3s, fs = k3[sel], f[sel]
            k3max = float(np.max(np.abs(k3s)))
            fmax = float(np.max(np.abs(fs))) if minus == "SS" else 0.0

            def weight(s: NDArray) -> NDArray:
                b = geo.h + gn * s
                d = _rect_d(b, k3s, g3, length, t_mm)
                if minus == "CC":
                    d = d - length * np.sinc(length * k3s)[None, :]
                elif minus == "SS":
                    shift = np.exp(1j * _TWO_PI * np.outer(b, fs))
                    d = d - (t_mm * np.sinc(t_mm * fs) / g3)[None, :] * shift
                return d

            def change(sa: float, sb: float) -> float:
                b_ends = np.array([geo.h + gn * sa, geo.h + gn * sb])
                ends = _rect_interval(b_ends, g3, length, t_mm)
                moved = float(np.sum(np.abs(ends[1] - ends[0])))
                return math.pi * k3max * moved + _TWO_PI * fmax * gn * abs(sb - sa)

            return _chord_quadrature(
                self._outline, g_hat, k1[sel], k2[sel], weight, change, kinks_s, scale=scale,
                **where,
            )  # fmt: skip

        out = np.zeros(k3.shape, dtype=np.complex128)

        def add(kind: str, transform: Callable, **where: object) -> None:
            """One regime's part: closed form, or quadrature where the mixed form loses digits."""
            if kind in ("CC", "SS"):
                out[:] += terms(kind, transform, every)
                return
            if good.size:
                out[good] += terms(kind, transform, good)
            if bad.size:
                out[bad] += quadrature(bad, **where)

        if gn == 0.0 or b_max <= b_min:
            kind = next((r[2] for r in regimes if r[0] <= geo.h <= r[1]), None)
            if kind is not None:
                add(kind, self._section_ft)
        elif self._outline.vertices is not None:
            verts = self._outline.vertices
            for b0, b1, kind in regimes:
                if b1 <= b_min or b0 >= b_max:
                    continue
                s_range = ((b0 - geo.h) / gn, (b1 - geo.h) / gn)
                if b0 <= b_min and b_max <= b1:
                    add(kind, self._section_ft, s_range=s_range)
                    continue
                piece = _clip_strip(verts, g_hat, *s_range)
                transform = functools.partial(_polygon_transform, piece)
                add(kind, transform, s_range=s_range)
        else:
            centres, radius = self._outline.centres, self._outline.radius
            s_c = centres @ g_hat
            b_lo, b_hi = geo.h + gn * (s_c - radius), geo.h + gn * (s_c + radius)
            regime_of = np.full(len(centres), -1)
            for i, (b0, b1, _kind) in enumerate(regimes):
                regime_of[(b_lo >= b0) & (b_hi <= b1)] = i
            regime_of[(b_lo >= half + e) | (b_hi <= -half - e)] = -2
            for i, (_b0, _b1, kind) in enumerate(regimes):
                members = np.nonzero(regime_of == i)[0]
                if members.size == len(centres):
                    add(kind, self._section_ft, disks=members)
                elif members.size:
                    transform = functools.partial(_disk_subset_transform, centres[members], radius)
                    add(kind, transform, disks=members)
            cut = np.nonzero(regime_of == -1)[0]
            for j in cut:
                out += self._cut_disk(j, regimes, b_lo[j], b_hi[j], gn, geo.h, terms, quadrature)
        return geo.phase * out

    def _cut_disk(
        self,
        j: int,
        regimes: list[tuple[float, float, str]],
        b_lo: float,
        b_hi: float,
        gn: float,
        h: float,
        terms: Callable,
        quadrature: Callable,
    ) -> NDArray[np.complex128]:
        """A disk cut by regime boundaries: main regime in closed form, the rest by quadrature.

        The main regime is the both-end-faces or both-slab-faces regime that
        covers most of the disk's heights; the disk's whole transform is taken
        with that regime's ``D``, and the quadrature adds ``D - D_main`` over
        the parts outside it only (for a large disk that the slab edge
        crosses near its rim, a thin segment). Without such a regime the
        whole disk is integrated by quadrature.
        """
        centre = self._outline.centres[j : j + 1]
        radius = self._outline.radius
        best, best_len = None, 0.0
        for b0, b1, kind in regimes:
            overlap = min(b1, b_hi) - max(b0, b_lo)
            if kind in ("CC", "SS") and overlap > best_len:
                best, best_len = (b0, b1, kind), overlap
        disk = functools.partial(_disk_subset_transform, centre, radius)
        if best is None:
            return quadrature(None, disks=np.array([j]))
        b0, b1, kind = best
        main = terms(kind, disk, None)
        skip = ((b0 - h) / gn, (b1 - h) / gn)
        return main + quadrature(None, disks=np.array([j]), skip=skip, minus=kind)

    # ------------------------------------------------------------------ smooth profiles

    def _normal_quadrature(
        self, geo: _Geometry, profile: SliceProfile, scale: float
    ) -> NDArray[np.complex128]:
        """``integral P(nu) exp(-i 2 pi nu z0) F(k - nu n) d nu`` by Gauss-Legendre."""
        nu_max = profile.nu_max
        b_min, b_max = geo.b_min, geo.b_max
        e = abs(geo.g[2]) * self.length_mm / 2
        reach = max(abs(b_min - e), abs(b_max + e))
        n_nu = int(math.ceil(scale * (12 + math.ceil(_TWO_PI * nu_max * reach))))
        x, w = _gauss_legendre(n_nu)
        nu = nu_max * x
        weights = w * nu_max * profile.transform(nu) * np.exp(1j * _TWO_PI * nu * geo.h)
        g, kappa = geo.g, geo.kappa
        out = np.empty(kappa.shape[1], dtype=np.complex128)
        step = max(1, _CHUNK // n_nu)
        for start in range(0, kappa.shape[1], step):
            sl = slice(start, start + step)
            q1 = kappa[0, sl][None, :] - nu[:, None] * g[0]
            q2 = kappa[1, sl][None, :] - nu[:, None] * g[1]
            q3 = kappa[2, sl][None, :] - nu[:, None] * g[2]
            vals = self._section_ft(q1, q2) * (self.length_mm * np.sinc(self.length_mm * q3))
            out[sl] = _weighted_sum(weights, vals)
        return geo.phase * out


@dataclass(frozen=True)
class PrismGroup:
    """Prisms with the same matrix and centre, whose slab signals share their geometry.

    ``kappa = M^T k``, ``g``, ``h`` and the phase ``exp(-i 2 pi k.c)`` are
    computed once for the group, and the members whose end faces are clear of
    the slab share one closed form: a single
    :func:`mrisim.phantom.shapes2d.kspace_sum` of their cross-sections (which shares
    ``|q|`` and the disk envelopes of equal radii). A resolution insert (a
    block and its hole arrays) is one group.
    """

    prisms: tuple[Prism, ...]

    def __post_init__(self) -> None:
        first = self.prisms[0]
        for p in self.prisms[1:]:
            if not (
                np.array_equal(p.matrix, first.matrix)
                and np.array_equal(p.centre_mm, first.centre_mm)
            ):
                raise ValueError("a prism group's members must share matrix and centre")
        sections = tuple(dataclasses.replace(p.section, intensity=p.intensity) for p in self.prisms)
        object.__setattr__(self, "_sections", sections)

    @classmethod
    def of(cls, prisms: tuple[Prism, ...]) -> tuple[PrismGroup, ...]:
        """Prisms grouped by (matrix, centre), in order of first appearance."""
        groups: dict[bytes, list[Prism]] = {}
        for p in prisms:
            key = p.matrix.tobytes() + p.centre_mm.tobytes()
            groups.setdefault(key, []).append(p)
        return tuple(cls(tuple(members)) for members in groups.values())

    def slab_transform(
        self,
        k: NDArray[np.float64],
        normal: ArrayLike,
        z0_mm: float,
        profile: SliceProfile,
        *,
        quadrature_scale: float = 1.0,
    ) -> NDArray[np.complex128]:
        """The sum of the members' slab signals (see :meth:`Prism.slab_transform`)."""
        first = self.prisms[0]
        n = np.asarray(normal, dtype=np.float64)
        g = first._m_t @ n
        h = float(n @ first.centre_mm) - z0_mm
        support = profile.support_half_mm
        clear, other = [], []
        for i, p in enumerate(self.prisms):
            b_min = h - p._outline.support(-g[:2])
            b_max = h + p._outline.support(g[:2])
            e = abs(g[2]) * p.length_mm / 2
            if b_max + e <= -support or b_min - e >= support:
                continue
            if math.isfinite(support) and e > 0 and b_max <= e - support and b_min >= support - e:
                clear.append(i)
            else:
                other.append((i, b_min, b_max))
        out = np.zeros(k.shape[1], dtype=np.complex128)
        if not (clear or other) or k.shape[1] == 0:
            return out
        c = first.centre_mm
        phase = first._det * (np.exp(-1j * _TWO_PI * (c @ k)) if np.any(c) else 1.0)
        kappa = first._m_t @ k
        if clear:
            f = kappa[2] / g[2]
            sections = tuple(self._sections[i] for i in clear)
            lateral = kspace_sum(sections, kappa[0] - f * g[0], kappa[1] - f * g[1])
            shift = np.exp(1j * _TWO_PI * f * h)
            out += phase * profile.transform(f) * shift * lateral / abs(g[2])
        for i, b_min, b_max in other:
            p = self.prisms[i]
            geo = _Geometry(kappa, g, h, phase, b_min, b_max)
            if profile.kind == "rectangular":
                out += p.intensity * p._rect_regimes(geo, profile.thickness_mm, quadrature_scale)
            else:
                out += p.intensity * p._normal_quadrature(geo, profile, quadrature_scale)
        return out


def _rect_interval(b: NDArray, g3: float, length: float, t_mm: float) -> NDArray[np.float64]:
    """``[t_lo, t_hi]`` per height ``b`` (m,): ``|t| <= L/2`` and ``|b + g3 t| <= T/2``, (m, 2).

    An empty interval is returned as ``t_lo = t_hi``.
    """
    half = t_mm / 2
    if g3 == 0.0:
        inside = np.abs(b) <= half
        lo = np.where(inside, -length / 2, 0.0)
        hi = np.where(inside, length / 2, 0.0)
    else:
        lo = np.clip((-half - b) / g3, -length / 2, length / 2)
        hi = np.clip((half - b) / g3, -length / 2, length / 2)
    hi = np.maximum(hi, lo)
    return np.stack([lo, hi], axis=1)


def _rect_d(b: NDArray, k3: NDArray, g3: float, length: float, t_mm: float) -> NDArray:
    """``D(b) = integral of exp(-i 2 pi kappa3 t)`` over the t-interval, cancellation-free.

    ``b`` (m,) heights, ``k3`` (n,) local axis frequencies; returns (m, n).
    """
    ends = _rect_interval(b, g3, length, t_mm)
    lo, hi = ends[:, 0], ends[:, 1]
    width = (hi - lo)[:, None]
    mid = (0.5 * (lo + hi))[:, None]
    return width * np.sinc(k3[None, :] * width) * np.exp(-1j * _TWO_PI * k3[None, :] * mid)


def _regime_terms(
    kind: str,
    transform: Callable[[NDArray, NDArray], NDArray],
    k1: NDArray,
    k2: NDArray,
    k3: NDArray,
    f: NDArray,
    g12: NDArray,
    g3: float,
    h: float,
    length: float,
    t_mm: float,
) -> NDArray[np.complex128]:
    """``A S_r(kappa12) + B exp(i 2 pi f h) S_r(kappa12 - f g12)`` for one regime."""
    if kind == "CC":
        return length * np.sinc(length * k3) * transform(k1, k2)
    shifted = np.exp(1j * _TWO_PI * f * h) * transform(k1 - f * g12[0], k2 - f * g12[1])
    if kind == "SS":
        return t_mm * np.sinc(t_mm * f) / g3 * shifted
    denom = 1j * _TWO_PI * k3
    if kind == "SC":
        a = -np.exp(-1j * np.pi * k3 * length) / denom
        b = np.exp(1j * np.pi * f * t_mm) / denom
    else:  # CS
        a = np.exp(1j * np.pi * k3 * length) / denom
        b = -np.exp(-1j * np.pi * f * t_mm) / denom
    return a * transform(k1, k2) + b * shifted


def _regimes(half: float, e: float) -> list[tuple[float, float, str]]:
    """The regimes of ``b`` (height above the slab centre) and what limits the t-interval.

    ``half = T/2``; ``e = g3 L / 2``. ``SC``: lower limit from the slab, upper
    from the end face; ``CC``: both end faces; ``SS``: both slab faces; ``CS``:
    lower from the end face, upper from the slab.
    """
    if e == 0.0:
        return [(-half, half, "CC")]
    if e < half:
        return [(-half - e, e - half, "SC"), (e - half, half - e, "CC"), (half - e, half + e, "CS")]
    return [(-half - e, half - e, "SC"), (half - e, e - half, "SS"), (e - half, half + e, "CS")]
