"""Retrospective correction of spokes: moving the coordinates and applying the phase equals
re-simulating the spoke at the corrected pose; the residual's parts; the moved weights;
and the hybrid recovery of the gold standard from a noise-free tracker."""

import copy

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mrisim.geometry.pose import Pose
from mrisim.phantom.files import load_phantom
from mrisim.recon.spoke_correction import (
    angular_widths_rad,
    move_spokes,
    moved_density,
    residual_motion,
    spoke_angles_rad,
)
from mrisim.run.builder import run_scenario
from mrisim.scanner.spoke_physics import PlanarPhysics, rotation_about_z
from mrisim.scanner.trajectory import RadialTrajectory
from mrisim.scenario import parse_scenario


def _stack(poses):
    return np.array([p.rotation for p in poses]), np.array([p.translation_mm for p in poses])


def test_moved_spokes_equal_spokes_simulated_at_the_corrected_pose():
    physics = PlanarPhysics(load_phantom("acr_slice1"))
    traj = RadialTrajectory(n_spokes=6, n=64, fov_mm=250.0, ordering="golden")
    kx, ky = traj.kspace_nominal()
    rng = np.random.default_rng(11)
    truth, applied, retro = [], [], []
    for _ in range(kx.shape[0]):
        truth.append(Pose(rotation_about_z(rng.uniform(-0.1, 0.1)), [*rng.uniform(-4, 4, 2), 0]))
        applied.append(Pose(rotation_about_z(rng.uniform(-0.1, 0.1)), [*rng.uniform(-4, 4, 2), 0]))
        retro.append(Pose(rotation_about_z(rng.uniform(-0.1, 0.1)), [*rng.uniform(-4, 4, 2), 0]))
    recorded = np.stack(
        [physics.signal(np.stack([kx[s], ky[s]]), truth[s], applied[s]) for s in range(kx.shape[0])]
    )
    residual = residual_motion(physics, *_stack(applied), *_stack(retro))
    kx_m, ky_m, corrected = move_spokes(kx, ky, recorded, residual)
    for s in range(kx.shape[0]):
        # what the FOV at the corrected pose records at the moved coordinates
        again = physics.signal(np.stack([kx_m[s], ky_m[s]]), truth[s], retro[s])
        np.testing.assert_allclose(
            corrected[s], again, rtol=1e-10, atol=1e-10 * np.abs(again).max()
        )
    # and with the true pose as the re-estimate, the moved spokes are the motion-free object
    residual = residual_motion(physics, *_stack(applied), *_stack(truth))
    kx_m, ky_m, corrected = move_spokes(kx, ky, recorded, residual)
    np.testing.assert_allclose(
        corrected, physics.phantom.kspace(kx_m, ky_m), atol=1e-9 * np.abs(corrected).max()
    )


def test_residual_parts_against_hand_values():
    physics = PlanarPhysics(load_phantom("acr_slice1"))
    applied = Pose(rotation_about_z(np.radians(2.0)), [1.0, 2.0, 0.0])
    retro_rot = Rotation.from_euler("xyz", [1.5, 0.0, 5.0], degrees=True).as_matrix()
    retro = Pose(retro_rot, [3.0, 2.0, 0.7])
    res = residual_motion(physics, *_stack([applied]), *_stack([retro]))
    assert np.degrees(res.in_plane_rad[0]) == pytest.approx(3.0)
    c, s = np.cos(np.radians(2.0)), np.sin(np.radians(2.0))
    np.testing.assert_allclose(res.shift_mm[0], [c * 2.0, -s * 2.0, 0.0])  # R_a^T (2, 0, 0)
    # the planar FOV never tilts: the tilt and z shift of the re-estimate are left over
    assert res.through_plane_deg[0] == pytest.approx(1.5)
    assert res.through_plane_mm[0] == pytest.approx(0.7)
    assert res.rotation_deg[0] == pytest.approx(3.0)


def test_angular_widths_and_moved_weights():
    np.testing.assert_allclose(angular_widths_rad(np.arange(8) * np.pi / 8), np.pi / 8)
    widths = angular_widths_rad([0.1, 0.2, 3.0])
    np.testing.assert_allclose(
        widths, [(0.1 + np.pi - 3.0 + 0.1) / 2, (0.1 + 2.8) / 2, (2.8 + 0.1 + np.pi - 3.0) / 2]
    )
    assert widths.sum() == pytest.approx(np.pi)
    traj = RadialTrajectory(n_spokes=21, n=32, fov_mm=250.0, ordering="golden")
    kx, ky = traj.kspace_nominal()
    np.testing.assert_allclose(spoke_angles_rad(kx, ky), traj.angles_rad, atol=1e-14)
    w = traj.density_compensation(method="pipe_menon")
    same = moved_density(kx, ky, kx.copy(), ky.copy(), w, method="pipe_menon", n=32, fov_mm=250.0)
    np.testing.assert_array_equal(same, w)  # nothing moved: the nominal weights, bit for bit
    # ramp: each moved spoke's own Voronoi width instead of pi / n_spokes
    ramp = traj.density_compensation()
    voronoi = moved_density(kx, ky, kx, ky, ramp, method="ramp", n=32, fov_mm=250.0)
    widths = angular_widths_rad(traj.angles_rad)
    np.testing.assert_allclose(voronoi / ramp, np.repeat(widths[:, None] * 21 / np.pi, 64, 1))
    # eight even spokes; spoke 3 moved a quarter gap towards spoke 4: spoke 4's width
    # becomes (0.75 + 1) / 2 gaps, spoke 2's (1 + 1.25) / 2, spoke 3's stays one gap
    even = RadialTrajectory(n_spokes=8, n=32, fov_mm=250.0, ordering="sequential")
    kx, ky = even.kspace_nominal()
    w = even.density_compensation()
    turn = np.pi / 8 / 4
    kx2, ky2 = kx.copy(), ky.copy()
    kx2[3] = np.cos(turn) * kx[3] - np.sin(turn) * ky[3]
    ky2[3] = np.sin(turn) * kx[3] + np.cos(turn) * ky[3]
    moved = moved_density(kx, ky, kx2, ky2, w, method="ramp", n=32, fov_mm=250.0)
    ratio = moved[:, 5] / w[:, 5]
    np.testing.assert_allclose(ratio, [1, 1, 1.125, 1, 0.875, 1, 1, 1], rtol=1e-12)
    same = moved_density(kx, ky, kx, ky, w, method="ramp", n=32, fov_mm=250.0)
    np.testing.assert_allclose(same, w, rtol=1e-12)  # even spokes, unmoved: the ramp itself


BASE = {
    "name": "hybrid_exact",
    "seed": 2,
    "image": {"n": 64, "fov_mm": 250.0},
    "acquisition": {"n_spokes": 101, "tr_ms": 5.0, "ordering": "sequential"},
    "motion": [
        {
            "type": "nod",
            "axis": "z",
            "amplitude_deg": 5.0,
            "onset_s": 0.05,
            "duration_s": 0.4,
            "translation_mm": [3.0, -2.0, 0.0],
        }
    ],
    # noise-free tracker, one sample at every spoke, no delay
    "tracker": {"sigma_mm": 0.0, "sigma_vectors": 0.0, "latency_ms": 0, "reference": "geometry"},
    "retrospective": {"enabled": True, "generic_half_window_ms": 0},
    # the correction itself, through the density-compensated adjoint (the ramp is the exact
    # quadrature of moved evenly spread spokes); the hybrid's default is cg
    "recon": {"method": "adjoint"},
    "estimators": ["oracle", "none"],
}


def test_hybrid_correction_recovers_the_gold_standard_from_a_noise_free_tracker():
    run = run_scenario(parse_scenario(copy.deepcopy(BASE)))
    none = run.estimators["none"]
    assert none.nrmse > 0.1  # uncorrected: the motion blurs the image
    assert none.hybrid.nrmse < 1e-3  # measured 3e-5 at n = 128 (docs/receive.md)
    assert none.hybrid.smoother == "generic"
    assert np.max(none.hybrid.rot_err_deg) < 1e-9
    oracle = run.estimators["oracle"]
    assert oracle.nrmse == 0.0 and oracle.hybrid.nrmse < 1e-12  # the residual is rounding


def test_hybrid_of_translations_is_exact():
    data = copy.deepcopy(BASE)
    data["motion"][0]["amplitude_deg"] = 0.0
    data["acquisition"]["ordering"] = "golden"
    data["recon"] = {"density": "pipe_menon"}  # unmoved spokes keep their weights bit for bit
    run = run_scenario(parse_scenario(data))
    assert run.estimators["none"].nrmse > 0.05
    assert run.estimators["none"].hybrid.nrmse < 1e-9
