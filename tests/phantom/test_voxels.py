"""The voxel phantom (voxels as boxes) against brute-force integration of its density.

References, each with its own discretisation error stated:

- the 3D transform against ``sum density(x) exp(-i 2 pi k.x) h^3`` over a grid
  of ``s^3`` points per voxel (aligned with the voxels): that midpoint sum is
  the exact transform times ``prod_i h sin(pi k_i D) / (sin(pi k_i h) D
  sinc(k_i D))`` (0.9% from 1 at s = 4 and |k| <= 0.5 / mm), so the corrected
  comparison is exact up to finufft's tolerance;
- the slab signal against ``sum density(x) p(n.x - z0) exp(-i 2 pi k.x) h^3``
  at s = 16 in the phantom frame, at random oblique poses: the reference's own
  error (s = 8 against s = 16) is about 1e-3 of the largest sample; the model
  (each voxel weighted by its exact overlap with the slab) differs from it by
  3e-3 to 1.4e-2 for a rectangular 3 mm slab through a block where most voxels
  are cut by a slab face (1.4e-3 with the cut voxels subdivided 4 x 4 x 4),
  and by about the reference's error for a Gaussian one.
"""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mrisim.phantom.slice_profile import SliceProfile
from mrisim.phantom.tissue import Tissue
from mrisim.phantom.voxels import VoxelPhantom, slab_weights

SHAPE = (6, 7, 8)


@pytest.fixture(scope="module")
def block() -> VoxelPhantom:
    return _block()


@functools.cache
def _block() -> VoxelPhantom:
    rng = np.random.default_rng(0)
    return VoxelPhantom(
        name="block",
        fractions={"a": rng.uniform(0.0, 1.0, SHAPE)},
        tissues={"a": Tissue(pd=1.0, t1_ms=1.0, t2_ms=np.inf)},
        origin_mm=np.array([-2.5, -3.0, -3.5]),
        nufft_eps=1e-12,
    )


def _grid(phantom: VoxelPhantom, s: int):
    h = phantom.voxel_mm / s
    axes = [
        phantom.origin_mm[i] - phantom.voxel_mm / 2 + h * (np.arange(SHAPE[i] * s) + 0.5)
        for i in range(3)
    ]
    x, y, z = np.meshgrid(*axes, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), z.ravel()]), h


def test_transform_matches_the_brute_force_sum_up_to_its_known_error(block):
    k = np.random.default_rng(1).uniform(-0.5, 0.5, (3, 10))
    pts, h = _grid(block, 4)
    brute = np.exp(-2j * np.pi * (k.T @ pts)) @ block.density(*pts) * h**3
    ours = block.kspace(*k)
    d = block.voxel_mm
    midpoint = np.prod(h * np.sin(np.pi * k * d) / np.sin(np.pi * k * h) / (d * np.sinc(k * d)), 0)
    scale = np.abs(ours).max()
    assert np.abs(brute - ours).max() / scale > 1e-3  # the reference's own error is visible
    assert np.abs(brute - ours * midpoint).max() / scale < 1e-10


def _spoke_on_a_line(seed: int, offset: bool) -> np.ndarray:
    """64 evenly spaced points of an oblique radial spoke (minus a coil frequency if ``offset``)."""
    rng = np.random.default_rng(seed)
    e = rng.normal(size=3)
    e /= np.linalg.norm(e)
    k = np.outer(e, np.linspace(-0.5, 0.5, 64, endpoint=False))
    return k - (rng.uniform(-0.05, 0.05, (3, 1)) if offset else 0.0)


@pytest.mark.parametrize("offset", [False, True])
def test_transform_on_one_line_matches_the_direct_sum(block, offset):
    """A spoke (the 1D Fourier-slice path) against the voxels' DFT summed term by term."""
    k = _spoke_on_a_line(3, offset)
    idx = np.stack(np.meshgrid(*(np.arange(m) for m in SHAPE), indexing="ij")).reshape(3, -1)
    centres = block.origin_mm[:, None] + block.voxel_mm * idx
    direct = np.exp(-2j * np.pi * (k.T @ centres)) @ block.values.ravel() * block.box_transform(k)
    ours = block.kspace(*k)
    assert np.abs(ours - direct).max() / np.abs(direct).max() < 1e-10


@pytest.mark.parametrize("offset", [False, True])
def test_slab_signal_on_one_line_matches_the_general_transform(block, offset):
    """The 1D path against the 2D/3D one: one point off the line sends the rest there."""
    n = Rotation.from_euler("xyz", [12.0, -7.0, 3.0], degrees=True).as_matrix()[2]
    k = _spoke_on_a_line(4, offset)
    off_line = np.hstack([k, [[0.01], [0.02], [0.03]]])
    profile = SliceProfile(thickness_mm=3.0)
    ours = block.slab_signal(k, n, 0.3, profile)
    general = block.slab_signal(off_line, n, 0.3, profile)[:-1]
    assert np.abs(ours - general).max() / np.abs(general).max() < 1e-10


def test_transform_at_zero_is_the_sum_of_values(block):
    assert block.kspace(0.0, 0.0, 0.0).real == pytest.approx(block.values.sum(), rel=1e-12)


@functools.cache
def _slab_case(seed: int, kind: str):
    """A random oblique pose's normal, k, profile and the s = 16 brute-force slab signal."""
    block = _block()
    rng = np.random.default_rng(seed)
    rot = Rotation.from_euler("xyz", rng.uniform(-20, 20, 3), degrees=True).as_matrix()
    n = rot[2]
    k = rot.T @ np.vstack([rng.uniform(-0.5, 0.5, (2, 8)), np.zeros((1, 8))])
    profile = SliceProfile(kind=kind, thickness_mm=3.0)
    pts, h = _grid(block, 16)
    rho = block.density(*pts) * profile.weight(n @ pts - 0.3)
    brute = np.exp(-2j * np.pi * (k.T @ pts)) @ rho * h**3
    return n, k, profile, brute


@pytest.mark.parametrize(("kind", "tol"), [("rectangular", 2e-2), ("gaussian", 1.5e-3)])
@pytest.mark.parametrize("seed", [0, 1])
def test_slab_signal_matches_brute_force_integration(block, kind, tol, seed):
    n, k, profile, brute = _slab_case(seed, kind)
    ours = block.slab_signal(k, n, 0.3, profile)
    assert np.abs(brute - ours).max() / np.abs(brute).max() < tol


@pytest.mark.parametrize("seed", [0, 1])
def test_subdividing_the_cut_voxels_converges_to_brute_force(block, seed):
    """Rectangular slab: 1.4e-2 / 7.5e-3 / 1.4e-3 (seed 0) for m = 1, 2, 4."""
    n, k, profile, brute = _slab_case(seed, "rectangular")
    errors = [
        np.abs(brute - replace(block, subdivide=m).slab_signal(k, n, 0.3, profile)).max()
        for m in (1, 4)
    ]
    scale = np.abs(brute).max()
    assert errors[1] < errors[0] and errors[1] / scale < 3e-3


def test_an_axial_slab_weights_voxels_by_their_overlap(block):
    """n = z: a voxel's weight is the length of its z-interval inside the slab."""
    h = np.array([-2.2, -1.9, -0.4, 0.0, 1.6, 2.1])
    w = slab_weights(h, (0.0, 0.0, 1.0), 1.0, SliceProfile(thickness_mm=3.0))
    expected = np.clip(np.minimum(h + 0.5, 1.5) - np.maximum(h - 0.5, -1.5), 0.0, 1.0)
    np.testing.assert_allclose(w, expected, atol=1e-15)


def test_oblique_weights_are_the_mean_of_the_profile_over_the_voxel():
    """Against a 60^3-point midpoint average over the cube (error ~1e-3 at the cut)."""
    n = np.array([0.3, -0.2, 0.9])
    n /= np.linalg.norm(n)
    ax = (np.arange(60) + 0.5) / 60 - 0.5
    v = np.stack(np.meshgrid(ax, ax, ax, indexing="ij")).reshape(3, -1)
    s = n @ v
    for kind, thickness in (("rectangular", 3.0), ("rectangular", 0.6), ("gaussian", 3.0)):
        profile = SliceProfile(kind=kind, thickness_mm=thickness)
        h = np.array([-2.0, -1.3, 0.0, 0.9, 1.45, 1.9]) * thickness / 3.0
        w = slab_weights(h, n, 1.0, profile)
        ref = np.array([profile.weight(hh + s).mean() for hh in h])
        np.testing.assert_allclose(w, ref, atol=3e-3)


def test_density_is_the_voxel_holding_the_point(block):
    i, j, l_ = 2, 5, 7
    centre = block.origin_mm + np.array([i, j, l_])
    assert block.density(*(centre + 0.49)) == block.values[i, j, l_]
    assert block.density(*(centre - 0.5)) == block.values[i, j, l_]
    assert block.density(100.0, 0.0, 0.0) == 0.0
