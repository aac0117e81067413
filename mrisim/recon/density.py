"""Density compensation of the reconstruction: the scanner's two, and Voronoi cells.

:func:`density_weights` is the one place that turns a method name into weights:
``ramp`` and ``pipe_menon`` are :func:`mrisim.scanner.trajectory.density_compensation`;
``voronoi`` is :func:`voronoi_weights`, valid for any arrangement of samples
(moved golden-angle spokes included).

**Voronoi weights.** Each sample's weight is the area of its cell in the 2D
Voronoi diagram of the sample positions (:class:`scipy.spatial.Voronoi`,
Qhull), in (cycles/mm)^2 like the ramp's. Samples at the same position (the
centre sample of every spoke, or two spokes that cross at a sample) share one
cell and split its area evenly. The outer ring's cells are unbounded; they are
closed by a guard ring of points at ``r_max + dk`` (``r_max`` the largest
``|k|``, ``dk`` the readout step: the smallest distance between distinct
samples of a spoke), spaced ``dk`` apart along the ring, so that an outermost
sample's cell ends half a readout step beyond it, as the ramp's outermost
ring ``|k| dk dphi`` does. The guard points get no weight. On evenly spread
spokes the cells are the annular sectors of the ramp, ``|k| dk pi / n_spokes``
away from the centre (``tests/recon/test_density.py``); the centre's shared cell
is its Voronoi value, a disk of diameter about ``dk`` split among the spokes
(``dk^2 dphi / 4`` each, against the ramp's Euler-Maclaurin ``dk^2 dphi / 6``).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import Voronoi

from mrisim.scanner.trajectory import density_compensation

__all__ = ["DensityMethod", "DENSITY_METHODS", "density_weights", "voronoi_weights"]

DensityMethod = Literal["ramp", "pipe_menon", "voronoi"]

#: The density compensations a reconstruction accepts.
DENSITY_METHODS: tuple[str, ...] = ("ramp", "pipe_menon", "voronoi")

#: Positions closer than this fraction of the readout step are one sample.
_MERGE_FRACTION = 1e-6


def density_weights(
    kx: ArrayLike,
    ky: ArrayLike,
    *,
    method: DensityMethod,
    n: int,
    fov_mm: float,
    iterations: int = 10,
) -> NDArray[np.float64]:
    """Density weights (area elements, (cycles/mm)^2) of samples, shape of ``kx``.

    Parameters
    ----------
    kx, ky : array_like, shape (n_spokes, n_readout)
        Sample coordinates (cycles/mm).
    method : {"ramp", "pipe_menon", "voronoi"}
        See the module docstring.
    n, fov_mm : int, float
        Image grid (Pipe-Menon's).
    iterations : int
        Pipe-Menon iterations.
    """
    if method == "voronoi":
        return voronoi_weights(kx, ky)
    if method not in DENSITY_METHODS:
        raise ValueError(f"density method must be one of {DENSITY_METHODS}, got {method!r}")
    return density_compensation(kx, ky, method=method, n=n, fov_mm=fov_mm, iterations=iterations)


def voronoi_weights(kx: ArrayLike, ky: ArrayLike) -> NDArray[np.float64]:
    """Voronoi cell areas of the sample positions (module docstring), shape of ``kx``.

    Parameters
    ----------
    kx, ky : array_like, shape (n_spokes, n_readout)
        Sample coordinates (cycles/mm), one straight spoke per row.

    Returns
    -------
    ndarray
        Positive weights; their sum is the area inside the guard ring's
        bisectors, about ``pi (r_max + dk/2)^2``.
    """
    kx_arr = np.asarray(kx, dtype=np.float64)
    ky_arr = np.asarray(ky, dtype=np.float64)
    if kx_arr.shape != ky_arr.shape or kx_arr.ndim != 2 or kx_arr.shape[1] < 2:
        raise ValueError("Voronoi weights need kx, ky of the same shape (n_spokes, n_readout >= 2)")
    dk = float(np.min(np.hypot(np.diff(kx_arr, axis=1), np.diff(ky_arr, axis=1))))
    if not dk > 0:
        raise ValueError("the readout samples of every spoke must be distinct")
    points = np.column_stack([kx_arr.ravel(), ky_arr.ravel()])
    keys = np.round(points / (_MERGE_FRACTION * dk)).astype(np.int64)
    _, first, inverse, counts = np.unique(
        keys, axis=0, return_index=True, return_inverse=True, return_counts=True
    )
    unique = points[first]
    r_guard = float(np.max(np.hypot(unique[:, 0], unique[:, 1]))) + dk
    n_guard = max(8, math.ceil(2.0 * math.pi * r_guard / dk))
    phi = 2.0 * math.pi * np.arange(n_guard) / n_guard
    guard = r_guard * np.column_stack([np.cos(phi), np.sin(phi)])
    areas = _cell_areas(Voronoi(np.vstack([unique, guard])), unique.shape[0])
    return (areas[inverse.ravel()] / counts[inverse.ravel()]).reshape(kx_arr.shape)


def _cell_areas(diagram: Voronoi, n_cells: int) -> NDArray[np.float64]:
    """Shoelace areas of the first ``n_cells`` input points' cells (all bounded)."""
    regions = [diagram.regions[diagram.point_region[i]] for i in range(n_cells)]
    if any(-1 in r or not r for r in regions):
        raise ValueError("a sample's Voronoi cell is unbounded: the guard ring does not close it")
    lengths = np.array([len(r) for r in regions])
    flat = np.concatenate(regions)
    verts = diagram.vertices[flat]
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    # the next vertex of each polygon, cyclically
    nxt = np.arange(flat.size) + 1
    nxt[starts + lengths - 1] = starts
    cross = verts[:, 0] * verts[nxt, 1] - verts[nxt, 0] * verts[:, 1]
    return 0.5 * np.abs(np.add.reduceat(cross, starts))
