"""Slice physics from a scenario: the keys, their one-line errors, the gold standard."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from mrisim.cli import main
from mrisim.phantom.files import load_phantom
from mrisim.run.builder import build_physics, prepare, run_scenario
from mrisim.scanner.slice_physics import SlicePhysics
from mrisim.scanner.spoke_physics import PlanarPhysics
from mrisim.scenario import parse_scenario


@pytest.fixture
def slice_scenario(small_scenario):
    sc = copy.deepcopy(small_scenario)
    sc["phantom"] = "acr"
    sc["motion"] = [
        {"type": "nod", "axis": "x", "amplitude_deg": 4.0, "onset_s": 0.05, "duration_s": 0.4,
         "translation_mm": [0.0, 1.0, 1.5]},
        {"type": "drift", "rate_deg_per_s": [0.0, 2.0, 0.5]},
    ]  # fmt: skip
    return sc


def test_physics_defaults_follow_the_phantom(small_scenario, slice_scenario):
    planar = prepare(parse_scenario(small_scenario)).physics
    assert isinstance(planar, PlanarPhysics)
    physics = build_physics(parse_scenario(slice_scenario), load_phantom("acr"))
    assert isinstance(physics, SlicePhysics)
    assert physics.position_mm == 0.0 and physics.profile.thickness_mm == 5.0
    assert physics.profile.kind == "rectangular"


def test_oracle_acquisition_is_the_slice_gold_standard_bit_for_bit(slice_scenario):
    slice_scenario["estimators"] = ["oracle", "none"]
    run = run_scenario(parse_scenario(slice_scenario))
    oracle = run.estimators["oracle"]
    np.testing.assert_array_equal(oracle.acquisition.kspace, run.gold_kspace)
    assert oracle.nrmse == 0.0 and oracle.ssim == 1.0
    assert run.estimators["none"].nrmse > 0.02


def test_through_plane_motion_reaches_the_slice_image_and_not_the_planar_one(slice_scenario):
    slice_scenario["estimators"] = ["none"]
    slice_scenario["motion"] = [{"type": "step", "onset_s": 0.0, "translation_mm": [0, 0, 1.0]}]
    sliced = run_scenario(parse_scenario(slice_scenario))
    slice_scenario["acquisition"]["physics"] = "planar"
    planar = run_scenario(parse_scenario(slice_scenario))
    np.testing.assert_array_equal(planar.gold_kspace, sliced.gold_kspace)
    assert planar.estimators["none"].nrmse < 1e-12
    assert sliced.estimators["none"].nrmse > 5e-3


@pytest.mark.parametrize(
    ("acquisition", "field", "words"),
    [
        ({"slice_thickness_mm": 0.0}, "acquisition.slice_thickness_mm", "greater than 0"),
        ({"slice_thickness_mm": -2.0}, "acquisition.slice_thickness_mm", "greater than 0"),
        ({"slice_position": 200.0}, "acquisition.slice_position", "outside the phantom"),
        ({"slice_position": "slice12"}, "acquisition.slice_position", "named slices: slice1"),
        ({"slice_profile": "boxcar"}, "acquisition.slice_profile", "rectangular"),
        ({"physics": "bloch"}, "acquisition.physics", "slice"),
    ],
)
def test_bad_slice_keys_exit_2_with_one_line(
    tmp_path, slice_scenario, write_yaml, capsys, acquisition, field, words
):
    slice_scenario["acquisition"].update(acquisition)
    out = tmp_path / "never"
    assert main(["run", str(write_yaml(slice_scenario)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err and words in err
    assert not out.exists()


def test_slice_physics_with_a_2d_phantom_exits_2(tmp_path, small_scenario, write_yaml, capsys):
    small_scenario["acquisition"]["physics"] = "slice"
    assert main(["validate", str(write_yaml(small_scenario))]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "acquisition.physics" in err and "3D phantom" in err and "acr_slice1" in err


def test_validate_accepts_a_slice_scenario(slice_scenario, write_yaml, capsys):
    slice_scenario["acquisition"].update(
        {"slice_profile": "windowed_sinc", "slice_time_bandwidth": 6, "slice_position": "slice11"}
    )
    assert main(["validate", str(write_yaml(slice_scenario))]) == 0
    assert "ok" in capsys.readouterr().out


def test_a_slice_run_writes_its_figures(tmp_path, slice_scenario, write_yaml):
    slice_scenario["estimators"] = ["oracle", "static"]
    out = tmp_path / "run"
    assert main(["run", str(write_yaml(slice_scenario)), "--out", str(out), "--no-progress"]) == 0
    assert {p.name for p in out.iterdir()} >= {"comparison.png", "poses.png", "metrics.json"}


def test_pose_rows_follow_the_motion():
    from mrisim.geometry.pose import Pose
    from mrisim.run.figures import has_through_plane_motion

    still = np.broadcast_to(np.eye(3), (4, 3, 3))
    shake = np.stack([Pose.from_euler_deg([0, 0, a], [0, 0, 0]).rotation for a in range(4)])
    nod = np.stack([Pose.from_euler_deg([a, 0, 0], [0, 0, 0]).rotation for a in range(4)])
    zero = np.zeros((4, 3))
    assert not has_through_plane_motion(still, zero)
    assert not has_through_plane_motion(shake, zero + [1.0, 2.0, 0.0])
    assert has_through_plane_motion(nod, zero)
    assert has_through_plane_motion(still, zero + [0.0, 0.0, 0.5])
