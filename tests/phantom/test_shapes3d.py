"""3D prisms: exact transforms and slab signals against brute-force integration of the density.

The references sum ``density(r) p(n.r - z0) exp(-i 2 pi k.r) h^3`` over a fine
grid of points (spacing ``h``) in a box around the prism: they use the
point-inside test and the profile's weight only, not the transforms. Shapes,
poses and slabs are drawn from a seeded generator, not chosen by hand; the
slabs are placed so that they cut the prisms (their end faces and sides), so
every regime of the rectangular profile's exact evaluation is exercised.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mrisim.phantom.shapes2d import Disk, DiskArray, Polygon, Rectangle
from mrisim.phantom.shapes3d import Prism
from mrisim.phantom.slice_profile import SliceProfile

SEED = 20261216
H_MM = 0.03


def _random_section(rng: np.random.Generator, kind: str):
    if kind == "disk":
        return Disk(
            radius_mm=rng.uniform(0.6, 1.1), intensity=1.0, centre_mm=rng.uniform(-0.3, 0.3, 2)
        )
    if kind == "rectangle":
        return Rectangle(
            size_mm=rng.uniform(0.8, 2.0, 2), intensity=1.0, angle_deg=rng.uniform(0, 180),
            centre_mm=rng.uniform(-0.3, 0.3, 2),
        )  # fmt: skip
    if kind == "polygon":  # a convex polygon: sorted random angles on an ellipse
        angles = np.sort(rng.uniform(0, 2 * np.pi, 5))
        radii = rng.uniform(0.7, 1.1, 2)
        pts = np.column_stack([radii[0] * np.cos(angles), radii[1] * np.sin(angles)])
        return Polygon(vertices_mm=tuple(map(tuple, pts)), intensity=1.0)
    return DiskArray(
        radius_mm=rng.uniform(0.25, 0.35), pitch_mm=0.8, n_x=2, n_y=2, intensity=1.0,
        angle_deg=rng.uniform(0, 90),
    )  # fmt: skip


def _random_prism(rng: np.random.Generator, kind: str, *, affine: bool = False) -> Prism:
    matrix = Rotation.random(random_state=rng.integers(2**31)).as_matrix()
    if affine:
        matrix = matrix @ (np.eye(3) + rng.uniform(-0.25, 0.25, (3, 3)))
    return Prism(
        section=_random_section(rng, kind),
        length_mm=rng.uniform(1.2, 2.5),
        centre_mm=rng.uniform(-0.5, 0.5, 3),
        matrix=matrix,
        intensity=rng.uniform(0.5, 1.5),
    )


def _grid_points(prism: Prism, half_mm: float = 2.6) -> np.ndarray:
    axes = [np.arange(c - half_mm, c + half_mm, H_MM) + H_MM / 2 for c in prism.centre_mm]
    x, y, z = np.meshgrid(*axes, indexing="ij")
    inside = prism.contains(x, y, z)
    return np.stack([x[inside], y[inside], z[inside]])


def _brute(points: np.ndarray, k: np.ndarray, weight: np.ndarray | None = None) -> np.ndarray:
    phase = np.exp(-2j * np.pi * (k.T @ points))
    w = np.ones(points.shape[1]) if weight is None else weight
    return (phase * w).sum(axis=1) * H_MM**3


KINDS = ["disk", "rectangle", "polygon", "disk_array"]


@pytest.mark.parametrize("kind", KINDS)
def test_3d_transform_matches_brute_force_integration(kind):
    rng = np.random.default_rng([SEED, KINDS.index(kind)])
    prism = _random_prism(rng, kind, affine=kind == "rectangle")
    k = rng.uniform(-0.4, 0.4, (3, 8))
    points = _grid_points(prism, half_mm=3.2 if kind == "rectangle" else 2.6)
    ref = prism.intensity * _brute(points, k)
    val = prism.kspace(k[0], k[1], k[2])
    scale = abs(prism.kspace(0.0, 0.0, 0.0))
    assert np.max(np.abs(val - ref)) < 2e-3 * scale


def _slab_case(rng: np.random.Generator, prism: Prism) -> tuple[np.ndarray, float, float]:
    """A random slab normal, and a thickness and centre that cut the prism."""
    normal = Rotation.random(random_state=rng.integers(2**31)).as_matrix()[:, 2]
    lo, hi = prism.height_range(normal)
    thickness = rng.uniform(0.3, 0.8) * (hi - lo)
    z0 = rng.uniform(lo, hi)
    return normal, thickness, z0


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("trial", range(3))
def test_rectangular_slab_signal_matches_brute_force_slab_sum(kind, trial):
    rng = np.random.default_rng([SEED, 10 + KINDS.index(kind), trial])
    prism = _random_prism(rng, kind)
    normal, thickness, z0 = _slab_case(rng, prism)
    profile = SliceProfile(kind="rectangular", thickness_mm=thickness)
    k = rng.uniform(-0.4, 0.4, (3, 6))
    points = _grid_points(prism)
    weight = profile.weight(normal @ points - z0)
    ref = prism.intensity * _brute(points, k, weight)
    val = prism.slab_transform(k, normal, z0, profile)
    assert np.max(np.abs(val - ref)) < 2e-3 * abs(prism.kspace(0.0, 0.0, 0.0))


@pytest.mark.parametrize("kind", ["disk", "polygon", "disk_array"])
def test_gaussian_slab_signal_matches_brute_force_slab_sum(kind):
    rng = np.random.default_rng([SEED, 20 + KINDS.index(kind)])
    prism = _random_prism(rng, kind)
    normal, thickness, z0 = _slab_case(rng, prism)
    profile = SliceProfile(kind="gaussian", thickness_mm=thickness)
    k = rng.uniform(-0.4, 0.4, (3, 6))
    points = _grid_points(prism)
    ref = prism.intensity * _brute(points, k, profile.weight(normal @ points - z0))
    val = prism.slab_transform(k, normal, z0, profile)
    assert np.max(np.abs(val - ref)) < 2e-3 * abs(prism.kspace(0.0, 0.0, 0.0))


def test_windowed_sinc_slab_signal_matches_brute_force_slab_sum():
    rng = np.random.default_rng([SEED, 30])
    prism = _random_prism(rng, "rectangle")
    normal, thickness, z0 = _slab_case(rng, prism)
    profile = SliceProfile(kind="windowed_sinc", thickness_mm=thickness, time_bandwidth=6.0)
    k = rng.uniform(-0.4, 0.4, (3, 6))
    points = _grid_points(prism)
    w = normal @ points - z0
    table = np.linspace(w.min(), w.max(), 4001)  # p is smooth: tabulate, then interpolate
    weight = np.interp(w, table, profile.weight(table))
    ref = prism.intensity * _brute(points, k, weight)
    val = prism.slab_transform(k, normal, z0, profile)
    assert np.max(np.abs(val - ref)) < 2e-3 * abs(prism.kspace(0.0, 0.0, 0.0))


@pytest.mark.parametrize("kind", KINDS)
def test_quadratures_have_converged_at_the_default_node_rule(kind):
    """Doubling every quadrature's nodes changes the result by < 1e-8 of F(0)."""
    rng = np.random.default_rng([SEED, 40 + KINDS.index(kind)])
    k = rng.uniform(-0.5, 0.5, (3, 64))
    for profile_kind in ("rectangular", "gaussian", "windowed_sinc"):
        prism = _random_prism(rng, kind)
        normal, thickness, z0 = _slab_case(rng, prism)
        profile = SliceProfile(kind=profile_kind, thickness_mm=thickness)
        base = prism.slab_transform(k, normal, z0, profile)
        fine = prism.slab_transform(k, normal, z0, profile, quadrature_scale=2.0)
        assert np.max(np.abs(fine - base)) < 1e-8 * abs(prism.kspace(0.0, 0.0, 0.0))


def test_a_slab_holding_the_whole_prism_gives_its_3d_transform():
    rng = np.random.default_rng([SEED, 50])
    for kind in KINDS:
        prism = _random_prism(rng, kind)
        normal = Rotation.random(random_state=rng.integers(2**31)).as_matrix()[:, 2]
        lo, hi = prism.height_range(normal)
        profile = SliceProfile(kind="rectangular", thickness_mm=4 * (hi - lo))
        k = rng.uniform(-0.4, 0.4, (3, 16))
        k -= np.outer(normal, normal @ k)  # in the slab's plane: exp(-i 2 pi k.r) sees no p
        val = prism.slab_transform(k, normal, 0.5 * (lo + hi), profile)
        np.testing.assert_allclose(val, prism.kspace(*k), rtol=0, atol=1e-12 * abs(val).max())


def test_a_prism_outside_the_slab_gives_nothing():
    prism = Prism(section=Disk(radius_mm=1.0, intensity=1.0), length_mm=2.0)
    profile = SliceProfile(kind="rectangular", thickness_mm=1.0)
    k = np.ones((3, 4)) * 0.1
    assert np.all(prism.slab_transform(k, (0.0, 0.0, 1.0), 1.6, profile) == 0)


def test_an_invalid_matrix_or_length_is_refused():
    with pytest.raises(ValueError, match="invertible"):
        Prism(section=Disk(radius_mm=1.0, intensity=1.0), length_mm=1.0, matrix=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="length_mm"):
        Prism(section=Disk(radius_mm=1.0, intensity=1.0), length_mm=0.0)
