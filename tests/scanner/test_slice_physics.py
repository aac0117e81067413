"""The slice-selective spoke model against a brute-force sum over a finely sampled slab.

The reference integrates what the scanner measures in its FOV frame: a point
``r`` of the FOV frame is the scanner point ``R_hat r + d_hat``, where the
moved object has density ``rho(R^T (R_hat r + d_hat - d))``; it is weighted by
the slab profile ``p(r_z - z0)`` and the readout phase ``exp(-i 2 pi k.r)``.
This is the integral before the change of variables ``Q = R_hat^T R``,
``delta = R_hat^T (d - d_hat)`` that the model uses.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from mrisim.geometry.pose import Pose
from mrisim.phantom.files import load_phantom
from mrisim.phantom.shapes2d import Disk, Rectangle
from mrisim.phantom.slice_profile import SliceProfile
from mrisim.scanner.slice_physics import MotionFreeSlice, SlicePhysics
from mrisim.scanner.spoke_physics import PlanarPhysics

SEED = 20261217
H_MM = 0.04

SMALL = {
    "name": "small3d",
    "dimensions": 3,
    "slices": {"middle": 0.0},
    "shapes": [
        {"type": "prism", "section": {"type": "disk", "radius_mm": 1.5}, "length_mm": 3.0,
         "intensity": 1.0},
        {"type": "prism", "section": {"type": "rectangle", "size_mm": [1.2, 0.8],
                                      "centre_mm": [0.4, 0.2]},
         "axis": "x", "length_mm": 2.0, "rotation_deg": [0.0, 20.0, 0.0], "intensity": -0.6},
        {"type": "prism", "section": {"type": "polygon",
                                      "vertices_mm": [[-1.0, -0.5], [0.6, -0.8], [0.2, 0.9]]},
         "axis": "y", "length_mm": 1.6, "centre_mm": [0.3, -0.2, 0.4], "shear": [0.3, -0.2],
         "intensity": 0.7},
    ],
}  # fmt: skip


@pytest.fixture
def small_phantom(tmp_path):
    path = tmp_path / "small3d.yaml"
    path.write_text(yaml.safe_dump(SMALL, sort_keys=False))
    return load_phantom(path)


def _brute_signal(phantom, profile, z0, k, true_pose, est_pose):
    """What the scanner records, summed over a grid in the FOV frame."""
    axes = [np.arange(-3.2, 3.2, H_MM) + H_MM / 2] * 3
    x, y, z = (a.ravel() for a in np.meshgrid(*axes, indexing="ij"))
    r_fov = np.stack([x, y, z])
    scanner = est_pose.rotation @ r_fov + est_pose.translation_mm[:, None]
    u = true_pose.rotation.T @ (scanner - true_pose.translation_mm[:, None])
    rho = phantom.density(u[0], u[1], u[2])
    keep = rho != 0
    w = r_fov[2, keep] - z0
    if profile.kind == "rectangular":  # the grid's z-planes are the slab's: exact cell fractions
        half = profile.thickness_mm / 2
        inside = np.minimum(w + H_MM / 2, half) - np.maximum(w - H_MM / 2, -half)
        weight = rho[keep] * np.clip(inside / H_MM, 0.0, 1.0)
    else:
        weight = rho[keep] * profile.weight(w)
    phase = np.exp(-2j * np.pi * (k.T @ r_fov[:, keep]))
    return (phase * weight).sum(axis=1) * H_MM**3 / profile.integral_mm


def _random_pose(rng, deg, mm):
    return Pose.from_euler_deg(rng.normal(0, deg, 3), rng.normal(0, mm, 3))


@pytest.mark.parametrize("profile_kind", ["rectangular", "gaussian"])
@pytest.mark.parametrize("trial", range(3))
def test_spoke_signal_matches_brute_force_slab_sum(small_phantom, profile_kind, trial):
    rng = np.random.default_rng([SEED, trial, len(profile_kind)])
    profile = SliceProfile(kind=profile_kind, thickness_mm=rng.uniform(0.8, 1.6))
    z0 = rng.uniform(-0.6, 0.6)
    physics = SlicePhysics(small_phantom, profile, z0)
    true_pose, est_pose = _random_pose(rng, 8.0, 0.5), _random_pose(rng, 8.0, 0.5)
    k_inplane = rng.uniform(-0.4, 0.4, (2, 5))
    k3 = np.vstack([k_inplane, np.zeros((1, 5))])
    model = physics.signal(k_inplane, true_pose, est_pose)
    ref = _brute_signal(small_phantom, profile, z0, k3, true_pose, est_pose)
    scale = abs(small_phantom.kspace(0, 0, 0)) / profile.integral_mm
    assert np.max(np.abs(model - ref)) < 3e-3 * scale


def test_spoke_signal_with_a_slice_normal_component_matches_brute_force(small_phantom):
    """A coil fixed in the scanner evaluates the model at k - R_fov^T f: k_z is not 0."""
    rng = np.random.default_rng([SEED, 99])
    profile = SliceProfile(kind="rectangular", thickness_mm=1.2)
    physics = SlicePhysics(small_phantom, profile, 0.2)
    true_pose, est_pose = _random_pose(rng, 10.0, 0.4), _random_pose(rng, 10.0, 0.4)
    r_fov, _ = physics.fov_frame(est_pose)
    coil_f = rng.uniform(-0.2, 0.2, 3)  # a coil harmonic (cycles/mm) in the scanner frame
    k = rng.uniform(-0.3, 0.3, (2, 4))
    k_shifted = np.vstack([k, np.zeros((1, 4))]) - (r_fov.T @ coil_f)[:, None]
    assert np.all(np.abs(k_shifted[2]) > 1e-3)
    model = physics.signal(k_shifted, true_pose, est_pose)
    ref = _brute_signal(small_phantom, profile, 0.2, k_shifted, true_pose, est_pose)
    scale = abs(small_phantom.kspace(0, 0, 0)) / profile.integral_mm
    assert np.max(np.abs(model - ref)) < 3e-3 * scale


def test_an_exact_estimate_gives_the_motion_free_slice_bit_for_bit(small_phantom):
    rng = np.random.default_rng([SEED, 7])
    physics = SlicePhysics(small_phantom, SliceProfile(thickness_mm=1.0), 0.1)
    pose = _random_pose(rng, 12.0, 1.0)
    k = rng.uniform(-0.4, 0.4, (2, 3, 5))
    identity = Pose.identity()
    np.testing.assert_array_equal(
        physics.signal(k, pose, pose), physics.signal(k, identity, identity)
    )
    assert physics.signal(k, pose, pose).shape == (3, 5)


def test_with_a_z_invariant_object_and_in_plane_motion_it_is_the_planar_model():
    """p constant over the object's length: the slice model reduces to the planar formula."""
    sections = [
        Disk(radius_mm=30.0, intensity=1.0),
        Rectangle(size_mm=(12.0, 5.0), centre_mm=(4.0, -6.0), angle_deg=25.0, intensity=-0.5),
    ]
    data = {
        "dimensions": 3,
        "shapes": [
            {"type": "prism", "section": {"type": "disk", "radius_mm": 30.0}, "length_mm": 60.0,
             "intensity": 1.0},
            {"type": "prism", "section": {"type": "rectangle", "size_mm": [12.0, 5.0],
                                          "centre_mm": [4.0, -6.0], "angle_deg": 25.0},
             "length_mm": 60.0, "intensity": -0.5},
        ],
    }  # fmt: skip
    from mrisim.phantom.phantom2d import Phantom
    from mrisim.phantom.phantom3d import parse_phantom3d

    phantom3d = parse_phantom3d(data, path=__import__("pathlib").Path("inline.yaml"))
    planar = PlanarPhysics(Phantom(name="p", shapes=tuple(sections)))
    slice_ = SlicePhysics(phantom3d, SliceProfile(thickness_mm=5.0), 1.0)
    rng = np.random.default_rng([SEED, 3])
    k = rng.uniform(-0.3, 0.3, (2, 40))
    for _ in range(3):
        true_pose = Pose.from_euler_deg([0, 0, rng.normal(0, 5)], [*rng.normal(0, 2, 2), 0.0])
        est_pose = Pose.from_euler_deg([0, 0, rng.normal(0, 5)], [*rng.normal(0, 2, 2), 0.0])
        np.testing.assert_allclose(
            slice_.signal(k, true_pose, est_pose), planar.signal(k, true_pose, est_pose),
            rtol=0, atol=1e-12 * 2827.4,
        )  # fmt: skip


def test_the_motion_free_slice_as_a_planar_object_sees_only_in_plane_motion(small_phantom):
    physics = SlicePhysics(small_phantom, SliceProfile(thickness_mm=1.0), 0.0)
    planar = PlanarPhysics(MotionFreeSlice(physics))
    k = np.random.default_rng(1).uniform(-0.3, 0.3, (2, 6))
    nod = Pose.from_euler_deg([6.0, 0.0, 0.0], [0.0, 0.0, 0.5])
    identity = Pose.identity()
    np.testing.assert_array_equal(
        planar.signal(k, nod, identity), physics.signal(k, identity, identity)
    )
    assert (
        np.max(np.abs(physics.signal(k, nod, identity) - physics.signal(k, identity, identity))) > 0
    )


def test_k_must_have_two_or_three_rows(small_phantom):
    physics = SlicePhysics(small_phantom, SliceProfile(thickness_mm=1.0), 0.0)
    with pytest.raises(ValueError, match="2 or 3 rows"):
        physics.signal(np.zeros((4, 2)), Pose.identity(), Pose.identity())
