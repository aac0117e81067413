"""A voxel array as a 3D phantom: voxels are uniform boxes, k-space by NUFFT, slabs by overlap.

The density is piecewise constant: voxel ``j`` (centre ``r_j``, cube of side
``D``) holds the value ``c_j``. Its 3D transform (``F(k) = integral rho(r)
exp(-i 2 pi k.r) dr``, ``docs/conventions.md``) is exact::

    F(k) = D^3 sinc(D kx) sinc(D ky) sinc(D kz) sum_j c_j exp(-i 2 pi k.r_j),

the sum a non-uniform DFT computed by finufft (type 3, relative tolerance
``nufft_eps``) over the voxels that are not zero; on the points of one radial
spoke it is a 1D transform of the voxels projected onto the spoke's direction
(the Fourier slice theorem), the same sum at a fraction of the cost.

**Slice selection** weights each voxel by its exact mean profile weight::

    w_j = (1 / D^3) integral_{cube_j} p(n.r - z0) dr = E[p(h_j + S)],

``h_j = n.r_j - z0`` and ``S = n.v`` for ``v`` uniform in the cube (the sum of
three centred uniforms of widths ``D |n_x|``, ``D |n_y|``, ``D |n_z|``), so the
slab signal is ``D^3 sinc(..) sum_j c_j w_j exp(-i 2 pi k.r_j)``. For a
rectangular profile ``w_j`` is the exact fraction of the voxel inside the slab
(the difference of two values of the closed-form CDF of ``S``); for the
smooth profiles it is ``integral P(nu) exp(i 2 pi nu h_j) prod_i sinc(nu n_i
D) d nu`` by Gauss-Legendre quadrature over the profile's band
(``quadrature_scale`` multiplies the node count), over the voxels within
``3 T`` of the slab centre (the Gaussian's support of
:mod:`mrisim.phantom.slice_profile`; the windowed sinc's tails beyond ``4 T``,
below 1e-3 of its peak, are dropped).

This is the voxel model's slab signal at voxel scale: exact for voxels wholly
inside or outside the slab, and for any voxel whenever ``k`` is normal to
``n`` and the slab is parallel to a voxel face (the motion-free slice of an
axial slab, at the in-plane ``k`` of every spoke). A voxel that a slab face
cuts obliquely keeps its overlap fraction but not the shape of its cut part:
the tests measure the difference against brute-force integration of
``density * p`` (up to about 1% of the largest sample at ``|k| = 0.5 / mm`` on
a block where most voxels are cut; the smooth Gaussian profile differs far
less). ``subdivide = m`` splits the cut voxels into ``m^3`` sub-cubes, each
weighted by its own overlap, and the difference falls about as ``1 / m^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.geometry.grid import pixel_grid_mm
from mrisim.phantom.slice_profile import SliceProfile, gauss_legendre
from mrisim.phantom.tissue import T1_WEIGHTED, Sequence, Tissue, spgr_signal
from mrisim.phantom.volume import named_slice_mm

__all__ = ["VoxelPhantom", "slab_weights"]

_TWO_PI = 2.0 * math.pi
#: Widths of S below this fraction of the largest are dropped (error below 1e-8).
_THIN = 1e-4
#: The windowed sinc's tails are dropped beyond this many thicknesses from the slab centre.
_SINC_REACH_T = 4.0


@dataclass(frozen=True)
class VoxelPhantom:
    """A named voxel array of tissue fractions with a sequence-dependent contrast.

    Attributes
    ----------
    name : str
    fractions : dict of str to ndarray, shape (nx, ny, nz)
        Each tissue class's fraction per voxel (``fractions[c][i, j, l]`` is the
        voxel at ``origin_mm + voxel_mm * (i, j, l)``).
    tissues : dict of str to Tissue
        The classes' PD, T1 and T2.
    sequence : Sequence
        The spoiled gradient echo that sets the contrast: voxel value
        ``sum_c fraction_c * spgr_signal(tissue_c, sequence)``.
    origin_mm : ndarray, shape (3,)
        Centre of voxel ``(0, 0, 0)`` (mm).
    voxel_mm : float
        Side of the (cubic) voxels (mm).
    regions, slices, description
        As for :class:`~mrisim.phantom.phantom3d.Phantom3D`.
    nufft_eps : float
        finufft's relative tolerance.
    subdivide : int
        ``m``: a voxel that a slab face cuts is split into ``m^3`` sub-cubes,
        each weighted by its own overlap (1: none; the error of the overlap
        model falls about as ``1 / m^2``, at ``m^3`` times the cut voxels' cost).
    """

    name: str
    fractions: dict[str, NDArray[np.floating]]
    tissues: dict[str, Tissue]
    origin_mm: NDArray[np.float64]
    voxel_mm: float = 1.0
    sequence: Sequence = T1_WEIGHTED
    regions: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)
    slices: dict[str, float] = field(default_factory=dict)
    description: str = ""
    nufft_eps: float = 1e-7
    subdivide: int = 1

    #: Marks a 3D phantom.
    dimensions = 3
    #: An anatomical phantom: score inside the gold standard's object support.
    score_mask = "object"

    # ------------------------------------------------------------------ the voxel model

    @property
    def shape(self) -> tuple[int, int, int]:
        """The voxel array's shape."""
        return next(iter(self.fractions.values())).shape  # type: ignore[return-value]

    def class_signals(self) -> dict[str, float]:
        """Each class's SPGR signal for the phantom's sequence."""
        return {c: spgr_signal(self.tissues[c], self.sequence) for c in self.fractions}

    @cached_property
    def values(self) -> NDArray[np.float64]:
        """The voxel values (the contrast), shape :attr:`shape`."""
        out = np.zeros(self.shape, dtype=np.float64)
        for c, s in self.class_signals().items():
            out += s * np.asarray(self.fractions[c], dtype=np.float64)
        return out

    @cached_property
    def _sparse(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Centres (m, 3) mm and values (m,) of the voxels that are not zero, sorted by z."""
        idx = np.nonzero(self.values)
        order = np.argsort(idx[2], kind="stable")
        idx = tuple(i[order] for i in idx)
        centres = np.asarray(self.origin_mm, dtype=np.float64) + self.voxel_mm * np.stack(
            idx, axis=1
        ).astype(np.float64)
        return centres, self.values[idx]

    @cached_property
    def _bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Smallest and largest centre coordinates of the voxels that are not zero (mm)."""
        centres, _ = self._sparse
        return centres.min(axis=0), centres.max(axis=0)

    def _near_plane(self, n: NDArray[np.float64], z0_mm: float, reach_mm: float) -> slice:
        """The z-sorted voxels that can lie within ``reach_mm`` of the plane ``n.r = z0``."""
        centres, _ = self._sparse
        if abs(n[2]) < 1e-6 or centres.shape[0] == 0:
            return slice(0, centres.shape[0])
        lo, hi = self._bounds
        corners = np.array(np.meshgrid(*zip(lo[:2], hi[:2], strict=True))).reshape(2, -1)
        lateral = n[:2] @ corners  # n_x x + n_y y over the array's corners
        z_a = (z0_mm - reach_mm - lateral) / n[2]
        z_b = (z0_mm + reach_mm - lateral) / n[2]
        z_min, z_max = min(z_a.min(), z_b.min()), max(z_a.max(), z_b.max())
        z = centres[:, 2]
        return slice(int(np.searchsorted(z, z_min)), int(np.searchsorted(z, z_max, side="right")))

    def with_sequence(self, sequence: Sequence) -> VoxelPhantom:
        """The same anatomy with the contrast of another sequence."""
        return replace(self, sequence=sequence)

    def crop(self, lo: tuple[int, int, int], hi: tuple[int, int, int]) -> VoxelPhantom:
        """The sub-array ``[lo, hi)`` of voxel indices, in place (for tests and studies)."""
        sl = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
        origin = np.asarray(self.origin_mm, dtype=np.float64) + self.voxel_mm * np.asarray(lo)
        return replace(
            self, fractions={c: f[sl] for c, f in self.fractions.items()}, origin_mm=origin
        )

    def box_transform(self, k: NDArray[np.float64]) -> NDArray[np.float64]:
        """``D^3 prod_i sinc(D k_i)``: one voxel's transform at ``k`` (3, n), centred."""
        d = self.voxel_mm
        return d**3 * np.prod(np.sinc(d * k), axis=0)

    def _nudft(
        self,
        centres: NDArray[np.float64],
        coeffs: NDArray,
        k: NDArray[np.float64],
        frame: NDArray[np.float64] | None = None,
    ) -> NDArray[np.complex128]:
        """``sum_j coeffs_j exp(-i 2 pi k.r_j)`` by finufft type 3 (in ``frame``'s coordinates).

        When every ``k`` lies on one straight line ``k_n = c + t_n e`` (one
        radial spoke, or one spoke minus one coil frequency), the sum is a 1D
        one: ``sum_j (coeffs_j exp(-i 2 pi c.r_j)) exp(-i 2 pi t_n (e.r_j))``,
        the sources projected onto the spoke's direction (the Fourier slice
        theorem). When every ``k`` has no component along the frame's z (the
        spokes of one slab in its plane), it is a 2D one over the sources'
        in-plane coordinates. Either is exactly the same sum as the 3D
        transform, at a fraction of its cost.
        """
        # finufft loads on the first transform, not with the phantom registry, so that
        # reading a scenario (which names the phantoms) stays free of the compiled kernels.
        import finufft

        if centres.shape[0] == 0 or k.shape[1] == 0:
            return np.zeros(k.shape[1], dtype=np.complex128)
        line = _on_one_line(k)
        if line is not None:
            offset, direction, t = line
            c = np.asarray(coeffs, dtype=np.complex128)
            if np.any(offset):
                c = c * np.exp(-1j * _TWO_PI * (centres @ offset))
            return finufft.nufft1d3(
                np.ascontiguousarray(centres @ direction), np.ascontiguousarray(c),
                _TWO_PI * t, isign=-1, eps=self.nufft_eps, nthreads=1,
            )  # fmt: skip
        if frame is not None:
            centres = centres @ frame.T
            k = frame @ k
        src = np.ascontiguousarray(centres.T)
        tgt = np.ascontiguousarray(_TWO_PI * k)
        c = np.ascontiguousarray(coeffs, dtype=np.complex128)
        if float(np.max(np.abs(tgt[2]))) * float(np.max(np.abs(src[2]))) < 1e-13:
            return finufft.nufft2d3(
                src[0], src[1], c, tgt[0], tgt[1], isign=-1, eps=self.nufft_eps, nthreads=1
            )
        return finufft.nufft3d3(
            src[0], src[1], src[2], np.ascontiguousarray(coeffs, dtype=np.complex128),
            tgt[0], tgt[1], tgt[2], isign=-1, eps=self.nufft_eps, nthreads=1,
        )  # fmt: skip

    def kspace(self, kx: ArrayLike, ky: ArrayLike, kz: ArrayLike) -> NDArray[np.complex128]:
        """Exact 3D transform of the voxel model at broadcastable frequencies (cycles/mm)."""
        kx, ky, kz = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (kx, ky, kz)))
        k = np.stack([kx.ravel(), ky.ravel(), kz.ravel()])
        centres, vals = self._sparse
        return (self.box_transform(k) * self._nudft(centres, vals, k)).reshape(kx.shape)

    def density(self, x_mm: ArrayLike, y_mm: ArrayLike, z_mm: ArrayLike) -> NDArray[np.float64]:
        """The value of the voxel holding each point (0 outside the array).

        Voxel ``i`` covers ``[origin + (i - 1/2) D, origin + (i + 1/2) D)`` on each axis.
        """
        return self._lookup(self.values, x_mm, y_mm, z_mm)

    def region_fractions(
        self, x_mm: ArrayLike, y_mm: ArrayLike, z_mm: ArrayLike
    ) -> dict[str, NDArray[np.float64]]:
        """Each class's fraction in the voxel holding each point (0 outside the array)."""
        return {c: self._lookup(f, x_mm, y_mm, z_mm) for c, f in self.fractions.items()}

    def _lookup(
        self, array: NDArray, x_mm: ArrayLike, y_mm: ArrayLike, z_mm: ArrayLike
    ) -> NDArray[np.float64]:
        """``array`` at the voxel holding each point, 0 outside."""
        x, y, z = np.broadcast_arrays(
            *(np.asarray(v, dtype=np.float64) for v in (x_mm, y_mm, z_mm))
        )
        origin = np.asarray(self.origin_mm, dtype=np.float64)
        idx = [np.floor((v - o) / self.voxel_mm + 0.5).astype(np.int64)
               for v, o in zip((x, y, z), origin, strict=True)]  # fmt: skip
        inside = np.ones(x.shape, dtype=bool)
        for i, n in zip(idx, self.shape, strict=True):
            inside &= (i >= 0) & (i < n)
        out = np.zeros(x.shape, dtype=np.float64)
        out[inside] = array[tuple(i[inside] for i in idx)]
        return out

    # ------------------------------------------------------------------ slices

    @property
    def z_range_mm(self) -> tuple[float, float]:
        """Smallest and largest z of the array at the reference pose (mm)."""
        z0 = float(self.origin_mm[2]) - self.voxel_mm / 2
        return z0, z0 + self.voxel_mm * self.shape[2]

    def slice_position_mm(self, position: str | float) -> float:
        """The z (mm) of a named slice, or ``position`` itself if it is a number."""
        return named_slice_mm(self.slices, position)

    def slab_signal(
        self,
        k: NDArray[np.float64],
        normal: ArrayLike,
        z0_mm: float,
        profile: SliceProfile,
        *,
        quadrature_scale: float = 1.0,
    ) -> NDArray[np.complex128]:
        """``integral rho(u) p(normal.u - z0) exp(-i 2 pi k.u) du`` of the voxel model.

        Each voxel weighted by its exact mean profile weight (module
        docstring); the interface of
        :meth:`mrisim.phantom.phantom3d.Phantom3D.slab_signal`. On one spoke
        the NUFFT is 1D; otherwise it runs in a frame whose z is the slab
        normal, where the selected voxels are a thin layer.
        """
        k = np.asarray(k, dtype=np.float64).reshape(3, -1)
        n = np.asarray(normal, dtype=np.float64)
        d = self.voxel_mm
        reach = _reach_mm(profile) + 0.5 * d * float(np.sum(np.abs(n)))
        window = self._near_plane(n, z0_mm, reach)
        centres, vals = self._sparse
        h = centres[window] @ n - z0_mm
        near = np.nonzero(np.abs(h) < reach)[0]
        w = slab_weights(h[near], n, d, profile, quadrature_scale=quadrature_scale)
        frame = _frame_with_z(n)
        m = self.subdivide
        keep = np.nonzero((w != 0) if m == 1 else (w == 1.0))[0]
        sel = window.start + near[keep]
        total = self.box_transform(k) * self._nudft(
            centres[sel], vals[sel] * w[keep], k, frame=frame
        )
        if m > 1:
            cut = window.start + near[(w != 0) & (w != 1.0)]
            grid = np.stack(np.meshgrid(*(np.arange(m),) * 3, indexing="ij")).reshape(3, -1).T
            offsets = d * ((grid + 0.5) / m - 0.5)
            sub = (centres[cut][:, None, :] + offsets[None, :, :]).reshape(-1, 3)
            sub_vals = np.repeat(vals[cut], offsets.shape[0])
            w_sub = slab_weights(
                sub @ n - z0_mm, n, d / m, profile, quadrature_scale=quadrature_scale
            )
            keep = w_sub != 0
            box = (d / m) ** 3 * np.prod(np.sinc(d / m * k), axis=0)
            total += box * self._nudft(sub[keep], sub_vals[keep] * w_sub[keep], k, frame=frame)
        return total

    def slice_regions(
        self, n: int, fov_mm: float, z0_mm: float, thickness_mm: float
    ) -> dict[str, NDArray[np.bool_]]:
        """Each class's pixels in the motion-free axial slab: mean fraction over it above 1/2.

        On the image grid (:mod:`mrisim.geometry.grid`), averaging the classes'
        fractions over planes about 0.5 mm apart through the slab ``|z - z0| <=
        thickness / 2``.
        """
        xx, yy = pixel_grid_mm(n, fov_mm)
        count = max(2, int(round(2 * thickness_mm)) + 1)
        planes = z0_mm + thickness_mm * np.linspace(-0.5, 0.5, count)
        means = {c: np.zeros(xx.shape) for c in self.fractions}
        for z in planes:
            for c, f in self.region_fractions(xx, yy, np.full(xx.shape, z)).items():
                means[c] += f / len(planes)
        return {c: m > 0.5 for c, m in means.items()}


def _reach_mm(profile: SliceProfile) -> float:
    """How far from the slab centre a voxel centre may lie and still be weighted (mm)."""
    if profile.kind == "windowed_sinc":
        return _SINC_REACH_T * profile.thickness_mm
    return profile.support_half_mm


def _on_one_line(
    k: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None:
    """``(c, e, t)`` with ``k[:, n] = c + t[n] e`` (``e`` a unit vector, ``c.e = 0``), or None.

    The points (3, n) lie on one line when each is within ``1e-12`` of the
    largest ``|k|`` of the line through the first point and the point
    farthest from it (rounding of a rotated spoke is about 1e-16 of it); the
    phase that distance can cost at 100 mm from the origin is below 1e-9.
    """
    if k.shape[1] < 2:
        return None
    first = k[:, 0]
    apart = np.linalg.norm(k - first[:, None], axis=0)
    far = int(np.argmax(apart))
    if apart[far] == 0.0:
        return None
    e = (k[:, far] - first) / apart[far]
    t = e @ k
    c = first - (e @ first) * e
    scale = float(np.max(np.abs(k)))
    if float(np.max(np.abs(k - c[:, None] - np.outer(e, t)))) > 1e-12 * scale:
        return None
    return c, e, t


def _frame_with_z(n: NDArray[np.float64]) -> NDArray[np.float64]:
    """A rotation whose third row is ``n``: it takes ``n`` to z."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(helper, n)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return np.stack([e1, e2, n])


def slab_weights(
    h_mm: NDArray[np.float64],
    normal: ArrayLike,
    voxel_mm: float,
    profile: SliceProfile,
    *,
    quadrature_scale: float = 1.0,
) -> NDArray[np.float64]:
    """The mean profile weight ``E[p(h + S)]`` of cubes at heights ``h`` (module docstring)."""
    n = np.asarray(normal, dtype=np.float64)
    widths = np.sort(voxel_mm * np.abs(n))[::-1]
    widths = widths[widths > _THIN * widths[0]]
    if profile.kind == "rectangular":
        half = profile.thickness_mm / 2
        spread = 0.5 * float(np.sum(widths))
        out = np.where(np.abs(h_mm) <= half - spread, 1.0, 0.0)
        band = np.nonzero((np.abs(h_mm) > half - spread) & (np.abs(h_mm) < half + spread))[0]
        hb = h_mm[band]
        if half >= spread:
            # A cube meets at most one face, and S is symmetric (1 - CDF(-s) = CDF(s)).
            out[band] = _uniform_sum_cdf(half - np.abs(hb), widths)
        else:
            out[band] = _uniform_sum_cdf(half - hb, widths) - _uniform_sum_cdf(-half - hb, widths)
        return out
    nu_max = profile.nu_max
    reach = float(np.max(np.abs(h_mm))) if h_mm.size else 0.0
    nodes = int(math.ceil(quadrature_scale * (16 + 1.2 * _TWO_PI * nu_max * reach)))
    x, w = gauss_legendre(nodes)
    nu = nu_max * x
    spectrum = w * nu_max * profile.transform(nu) * np.prod(np.sinc(np.outer(nu, widths)), axis=1)
    return np.cos(_TWO_PI * np.outer(h_mm, nu)) @ spectrum


def _uniform_sum_cdf(s: NDArray[np.float64], widths: NDArray[np.float64]) -> NDArray[np.float64]:
    """CDF at ``s`` of the sum of centred uniforms of the given widths (1 to 3 of them).

    ``(1 / (m! prod w)) sum over corners (-1)^|e| (s + sum w / 2 - e.w)_+^m``:
    the box spline's closed form; the caller drops widths that are too thin
    for it (below 1e-4 of the largest).
    """
    m = len(widths)
    corners = np.array(list(np.ndindex(*(2,) * m)), dtype=np.float64).reshape(-1, m)
    signs = (-1.0) ** corners.sum(axis=1)
    shift = np.asarray(s, dtype=np.float64) + 0.5 * float(np.sum(widths))
    x = shift[..., None] - corners @ widths
    np.maximum(x, 0.0, out=x)
    power = x.copy()
    for _ in range(m - 1):
        power *= x
    cdf = (power @ signs) / (math.factorial(m) * float(np.prod(widths)))
    return np.clip(cdf, 0.0, 1.0)
