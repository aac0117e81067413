"""The 3D Shepp-Logan head of ellipsoids: file, closed-form transform, slab signals.

References: a brute-force DFT of the rasterised ellipsoid (its midpoint rule's
error stated), and the slab signal as ``integral P(nu) exp(-i 2 pi nu z0) F(k -
nu n) d nu`` over the closed-form 3D transform ``F`` (an independent route:
the k-space quadrature along the slice normal).
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from mrisim.errors import MrisimInputError
from mrisim.geometry.pose import Pose
from mrisim.phantom.ellipsoids import Ellipsoid, EllipsoidPhantom
from mrisim.phantom.files import load_phantom
from mrisim.phantom.slice_profile import SliceProfile, gauss_legendre
from mrisim.scanner.slice_physics import SlicePhysics


@pytest.fixture(scope="module")
def head() -> EllipsoidPhantom:
    return load_phantom("shepp_logan3d")


def _oblique(seed: int, n_k: int = 24, kmax: float = 0.5):
    """A random slab normal and in-plane spoke frequencies rotated into the phantom frame."""
    rng = np.random.default_rng(seed)
    rot = Rotation.from_euler("xyz", rng.uniform(-8, 8, 3), degrees=True).as_matrix()
    k_fov = np.vstack([rng.uniform(-kmax, kmax, (2, n_k)), np.zeros((1, n_k))])
    return rot.T @ k_fov, rot[2]


def _nu_reference(phantom, k, n, z0, profile, nu_max, nodes):
    x, w = gauss_legendre(nodes)
    nu = nu_max * x
    kk = k[:, None, :] - nu[None, :, None] * n[:, None, None]
    f = phantom.kspace(kk[0], kk[1], kk[2])
    return (w * nu_max * profile.transform(nu) * np.exp(-2j * np.pi * nu * z0)) @ f


def test_the_file_is_koay_table_1(head):
    assert len(head.ellipsoids) == 10 and head.slice_position_mm("slice1") == -25.0
    a, b = head.ellipsoids[:2]
    np.testing.assert_allclose(a.semi_axes_mm, [69.0, 92.0, 90.0])
    assert (a.intensity, b.intensity) == (2.0, -0.8)
    # Ellipsoid c: long axis 41 mm at 108 deg from x, centred at (-22, 0, -25) mm.
    c = head.ellipsoids[2]
    np.testing.assert_allclose(
        c.rotation[:, 0], [np.cos(np.radians(108)), np.sin(np.radians(108)), 0]
    )
    assert head.density(-22.0, 0.0, -25.0) == pytest.approx(1.0)  # 2 - 0.8 - 0.2
    assert head.density(0.0, 0.0, 0.0) == pytest.approx(1.2)
    assert head.z_range_mm == (-90.0, 90.0)


def test_transform_at_zero_is_the_integral(head):
    expected = sum(e.intensity * e.volume_mm3 for e in head.ellipsoids)
    assert head.kspace(0.0, 0.0, 0.0).real == pytest.approx(expected, rel=1e-14)


def test_transform_matches_a_brute_force_dft():
    """One oblique ellipsoid on a 0.25 mm grid: the rasterisation's error is about 1e-3."""
    e = Ellipsoid(
        centre_mm=np.array([1.0, -0.5, 0.3]),
        semi_axes_mm=np.array([4.0, 2.5, 3.0]),
        rotation=Rotation.from_euler("xyz", [20, -30, 50], degrees=True).as_matrix(),
        intensity=1.5,
    )
    h = 0.25
    ax = np.arange(-6.0, 6.0, h) + h / 2
    x, y, z = np.meshgrid(ax, ax, ax, indexing="ij")
    rho = e.density(x, y, z).ravel()
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()])[:, rho != 0]
    rng = np.random.default_rng(3)
    k = rng.uniform(-0.3, 0.3, (3, 12))
    brute = (np.exp(-2j * np.pi * (k.T @ pts)) @ rho[rho != 0]) * h**3
    exact = e.kspace(k[0], k[1], k[2])
    assert np.max(np.abs(brute - exact)) / np.abs(e.kspace(0, 0, 0)) < 3e-3


@pytest.mark.parametrize("kind", ["gaussian", "windowed_sinc"])
def test_smooth_profile_slab_matches_the_k_space_quadrature(head, kind):
    """Independent route converges exponentially for band-limited P: agreement to 1e-9."""
    k, n = _oblique(1)
    profile = SliceProfile(kind=kind, thickness_mm=5.0)
    ours = head.slab_signal(k, n, -25.0, profile)
    ref = _nu_reference(head, k, n, -25.0, profile, profile.nu_max, 3000)
    assert np.max(np.abs(ours - ref)) / np.max(np.abs(ref)) < 1e-9


@pytest.mark.slow
def test_rectangular_slab_matches_the_truncated_k_space_quadrature(head):
    """P = T sinc(T nu) truncated at |nu| = 10 / mm: the reference's own error is ~1e-8."""
    k, n = _oblique(2, n_k=12)
    profile = SliceProfile(kind="rectangular", thickness_mm=5.0)
    ours = head.slab_signal(k, n, -25.0, profile)
    ref = _nu_reference(head, k, n, -25.0, profile, 10.0, 8000)
    assert np.max(np.abs(ours - ref)) / np.max(np.abs(ref)) < 1e-6


@pytest.mark.parametrize("kind", ["rectangular", "gaussian", "windowed_sinc"])
def test_slab_quadrature_has_converged(head, kind):
    k, n = _oblique(4, n_k=8, kmax=1.0)
    profile = SliceProfile(kind=kind, thickness_mm=3.0)
    one = head.slab_signal(k, n, 10.0, profile)
    three = head.slab_signal(k, n, 10.0, profile, quadrature_scale=3.0)
    assert np.max(np.abs(one - three)) / np.max(np.abs(three)) < 1e-10


def test_slice_physics_runs_it_and_the_oracle_is_the_gold_standard(head):
    physics = SlicePhysics(head, SliceProfile(thickness_mm=5.0), -25.0)
    k = np.random.default_rng(5).uniform(-0.5, 0.5, (2, 30))
    gold = physics.signal(k, Pose.identity(), Pose.identity())
    # Water-like normalisation: the motion-free slice at k = 0 is the in-slab area x intensity.
    assert np.all(np.isfinite(gold))
    moved = Pose.from_euler_deg([3.0, -2.0, 5.0], [1.0, 0.5, 2.0])
    a = physics.signal(k, moved, moved)
    np.testing.assert_allclose(a, gold, rtol=0, atol=1e-9 * np.abs(gold).max())


def test_bad_ellipsoid_file(tmp_path):
    path = tmp_path / "e.yaml"
    path.write_text(yaml.safe_dump({"dimensions": 3, "kind": "ellipsoids", "ellipsoids": [
        {"semi_axes": [1, -1, 1], "intensity": 1.0}]}))  # fmt: skip
    with pytest.raises(MrisimInputError, match=r"ellipsoids\[0\].semi_axes"):
        load_phantom(path)
    path.write_text(yaml.safe_dump({"dimensions": 3, "kind": "cones"}))
    with pytest.raises(MrisimInputError, match="unknown 3D phantom kind 'cones'"):
        load_phantom(path)
