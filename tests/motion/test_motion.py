"""Tests of mrisim.motion (components, model, trace files, volunteer trace) against hand
computations and independent references."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from mrisim.errors import MrisimInputError
from mrisim.geometry.so3 import rotation_angle_deg
from mrisim.motion.components import MotionComponent
from mrisim.motion.model import build_motion
from mrisim.motion.trace_files import read_trace_csv, write_trace_csv
from mrisim.motion.volunteer import volunteer_trace
from mrisim.tracker.model import TrackerConfig, simulate_tracking

ADAPTER = TypeAdapter(list[MotionComponent])
REPO = Path(__file__).resolve().parents[2]


def motion_of(items, *, duration_s=10.0, seed=0, base_dir=None):
    return build_motion(
        ADAPTER.validate_python(items),
        duration_s=duration_s,
        rng=np.random.default_rng(seed),
        base_dir=base_dir,
    )


def rot_x(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_z(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# --------------------------------------------------------------------- deterministic parts


def test_empty_and_still_are_identity():
    for items in ([], [{"type": "still"}]):
        m = motion_of(items)
        rot, d = m.rotations_translations(np.array([0.0, 3.0, 9.0]))
        np.testing.assert_array_equal(rot, np.broadcast_to(np.eye(3), (3, 3, 3)))
        np.testing.assert_array_equal(d, 0.0)


def test_nod_raised_cosine_by_hand():
    m = motion_of(
        [
            {
                "type": "nod",
                "onset_s": 1.0,
                "duration_s": 2.0,
                "amplitude_deg": 4.0,
                "translation_mm": [0, 2, -1],
            }
        ]
    )
    p = m.parameters([0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5])
    # 4 * 0.5 * (1 - cos(2 pi u / 2)) at u = -0.5, 0, 0.5, 1, 1.5, 2, 2.5
    np.testing.assert_allclose(p[:, 3], [0, 0, 2, 4, 2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(p[:, 4:], 0.0)
    np.testing.assert_allclose(p[3, :3], [0, 2, -1], atol=1e-12)
    np.testing.assert_allclose(p[2, :3], [0, 1, -0.5], atol=1e-12)


def test_hold_and_default_axes():
    m = motion_of(
        [{"type": "shake", "onset_s": 0.0, "duration_s": 2.0, "amplitude_deg": -3.0, "hold_s": 1.0}]
    )
    p = m.parameters([0.5, 1.0, 1.7, 2.0, 2.5, 3.0])
    np.testing.assert_allclose(p[:, 5], [-1.5, -3, -3, -3, -1.5, 0], atol=1e-12)
    np.testing.assert_allclose(p[:, [3, 4]], 0.0)


def test_vector_axis_rotation_is_about_that_axis():
    m = motion_of(
        [{"type": "nod", "axis": [1, 1, 0], "onset_s": 0, "duration_s": 2, "amplitude_deg": 10.0}]
    )
    rot, _ = m.rotations_translations([1.0])
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    np.testing.assert_allclose(rot[0] @ axis, axis, atol=1e-12)
    assert rotation_angle_deg(np.eye(3), rot[0]) == pytest.approx(10.0)
    # The sign convention: positive angle, right-handed about the axis.
    v = np.array([0.0, 0.0, 1.0])
    expected_cross = math.sin(math.radians(10.0)) * np.cross(axis, v)
    np.testing.assert_allclose(
        rot[0] @ v - math.cos(math.radians(10)) * v, expected_cross, atol=1e-12
    )


def test_step_before_after_and_ramp():
    m = motion_of(
        [{"type": "step", "onset_s": 2.0, "rot_deg": [0, 0, 3], "translation_mm": [1, -2, 0.5]}]
    )
    p = m.parameters([1.999, 2.0, 5.0])
    np.testing.assert_array_equal(p[0], 0.0)
    np.testing.assert_allclose(p[1], [1, -2, 0.5, 0, 0, 3])
    np.testing.assert_allclose(p[2], [1, -2, 0.5, 0, 0, 3])
    ramped = motion_of([{"type": "step", "onset_s": 2.0, "rot_deg": [0, 4, 0], "ramp_s": 1.0}])
    np.testing.assert_allclose(ramped.parameters([2.0, 2.5, 3.0, 4.0])[:, 4], [0, 2, 4, 4])


def test_drift_linear_and_held():
    m = motion_of(
        [
            {
                "type": "drift",
                "rate_deg_per_s": [0, 0, 0.5],
                "rate_mm_per_s": [0.1, 0, 0],
                "onset_s": 1.0,
                "until_s": 5.0,
            }
        ]
    )
    p = m.parameters([0.0, 1.0, 3.0, 5.0, 8.0])
    np.testing.assert_allclose(p[:, 5], [0, 0, 1.0, 2.0, 2.0])
    np.testing.assert_allclose(p[:, 0], [0, 0, 0.2, 0.4, 0.4])


def test_sinusoid_known_phases():
    m = motion_of([{"type": "sinusoid", "amplitude_mm": [0, 3, 0], "frequency_hz": 0.25}])
    np.testing.assert_allclose(m.parameters([0, 1, 2, 3])[:, 1], [0, 3, 0, -3], atol=1e-12)
    m = motion_of(
        [{"type": "sinusoid", "amplitude_deg": [0, 0, 2], "frequency_hz": 0.5, "phase_deg": 90}]
    )
    np.testing.assert_allclose(m.parameters([0, 1, 0.5])[:, 5], [2, -2, 0], atol=1e-12)


def test_composition_and_rotation_convention():
    m = motion_of(
        [
            {"type": "step", "onset_s": 0.0, "rot_deg": [5, 0, 0], "translation_mm": [1, 0, 0]},
            {"type": "drift", "rate_deg_per_s": [0, 0, 2], "rate_mm_per_s": [0, 1, 0]},
        ]
    )
    rot, d = m.rotations_translations([3.0])
    np.testing.assert_allclose(rot[0], rot_z(6.0) @ rot_x(5.0), atol=1e-12)  # extrinsic x then z
    np.testing.assert_allclose(d[0], [1, 3, 0])


def test_rotations_are_proper_and_pose_at_matches():
    m = motion_of(
        [
            {"type": "nod", "onset_s": 0.5, "duration_s": 3, "amplitude_deg": 20},
            {
                "type": "shake",
                "axis": [0.3, -1, 2],
                "onset_s": 1,
                "duration_s": 2,
                "amplitude_deg": 15,
                "translation_mm": [1, 2, 3],
            },
            {
                "type": "sinusoid",
                "amplitude_deg": [1, 2, 3],
                "amplitude_mm": [1, 1, 1],
                "frequency_hz": 0.3,
            },
            {"type": "smooth_random", "rms_deg": 2, "rms_mm": 1, "bandwidth_hz": 1.0},
        ]
    )
    t = np.linspace(0, 10, 41)
    rot, d = m.rotations_translations(t)
    assert rot.shape == (41, 3, 3) and d.shape == (41, 3)
    np.testing.assert_allclose(
        rot @ rot.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)
    for k in (0, 7, 40):
        pose = m.pose_at(float(t[k]))
        np.testing.assert_allclose(pose.rotation, rot[k], atol=1e-14)
        np.testing.assert_allclose(pose.translation_mm, d[k], atol=1e-14)


def test_motion_drives_tracker():
    m = motion_of([{"type": "nod", "axis": "z", "onset_s": 0, "duration_s": 1, "amplitude_deg": 5}])
    setup, samples = simulate_tracking(
        m, TrackerConfig(sigma_points_mm=0.0, sigma_vectors=0.0), 1.0, np.random.default_rng(0)
    )
    assert len(samples) == 201 and setup.n_points == 4


# --------------------------------------------------------------------------- smooth random


RANDOM = {"type": "smooth_random", "rms_deg": [0.5, 1.0, 2.0], "rms_mm": 1.5, "bandwidth_hz": 1.0}


def test_smooth_random_same_seed_same_motion():
    t = np.linspace(0, 20, 333)
    a = motion_of([RANDOM], duration_s=20, seed=7).parameters(t)
    b = motion_of([RANDOM], duration_s=20, seed=7).parameters(t)
    c = motion_of([RANDOM], duration_s=20, seed=8).parameters(t)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.1
    np.testing.assert_array_equal(a[0], 0.0)  # starts at the reference pose


def test_smooth_random_rms_and_spectrum():
    duration_s, fs_hz = 400.0, 20.0
    m = motion_of([RANDOM], duration_s=duration_s, seed=3)
    t = np.arange(int(duration_s * fs_hz)) / fs_hz
    p = m.parameters(t)
    rms = np.sqrt(np.mean(p**2, axis=0))
    np.testing.assert_allclose(rms, [1.5, 1.5, 1.5, 0.5, 1.0, 2.0], rtol=0.02)
    power = np.abs(np.fft.rfft(p - p.mean(axis=0), axis=0)) ** 2
    freq = np.fft.rfftfreq(t.size, d=1.0 / fs_hz)
    below = power[freq <= 2.0 * RANDOM["bandwidth_hz"]].sum(axis=0) / power.sum(axis=0)
    assert np.all(below > 0.95), below


def test_smooth_random_still_periods_flat_and_continuous():
    item = dict(RANDOM, still_periods_s=[[0, 2], [5, 8]], transition_s=0.5)
    m = motion_of([item], duration_s=15, seed=1)
    t = np.linspace(0, 15, 15001)
    p = m.parameters(t)
    for start, end in [(0, 2), (5, 8)]:
        seg = p[(t >= start) & (t <= end)]
        np.testing.assert_allclose(seg, np.broadcast_to(seg[0], seg.shape), atol=1e-12)
    np.testing.assert_array_equal(p[t <= 2], 0.0)
    assert np.abs(p[(t > 8.5) & (t < 15)] - p[t == 8][0]).max() > 0.05  # it moves again
    # Continuous: no jump between samples 1 ms apart beyond what a 1 Hz motion allows.
    assert np.abs(np.diff(p, axis=0)).max() < 0.05
    # Through transitions the clock slows smoothly: velocity near the still edges is small.
    vel = np.gradient(p, t, axis=0)
    near = (np.abs(t - 5) < 0.02) | (np.abs(t - 8) < 0.02)
    assert np.abs(vel[near]).max() < 0.1 * np.abs(vel).max()


def test_smooth_random_zero_rms_is_still():
    m = motion_of([{"type": "smooth_random", "bandwidth_hz": 2.0}], duration_s=5)
    np.testing.assert_array_equal(m.parameters(np.linspace(0, 5, 50)), 0.0)


# --------------------------------------------------------------------------- replay


def write_csv(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


TRACE = """t_s, tx_mm, ty_mm, tz_mm, rx_deg, ry_deg, rz_deg, quality
0.0, 0, 0, 0, 0, 0, 0, 1
1.0, 1, 2, 3, 4, 5, 6, 1
3.0, -1, 0, 1, 0, 1, 2, 1
"""


def _euler(p):
    """Pose matrices of parameter rows, built by hand as Rz Ry Rx (degrees)."""
    out = []
    for rx, ry, rz in np.radians(np.atleast_2d(p)[:, 3:]):
        cx, sx, cy, sy, cz, sz = (
            np.cos(rx),
            np.sin(rx),
            np.cos(ry),
            np.sin(ry),
            np.cos(rz),
            np.sin(rz),
        )
        r_x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
        r_y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
        r_z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        out.append(r_z @ r_y @ r_x)
    return np.array(out)


def test_replay_reproduces_and_interpolates(tmp_path):
    write_csv(tmp_path / "trace.csv", TRACE)
    m = motion_of([{"type": "replay", "file": "trace.csv"}], base_dir=tmp_path)
    p = m.parameters([0.0, 1.0, 3.0, 2.0, -1.0, 10.0])
    np.testing.assert_allclose(p[1], [1, 2, 3, 4, 5, 6], atol=1e-12)
    np.testing.assert_allclose(p[2], [-1, 0, 1, 0, 1, 2], atol=1e-12)
    np.testing.assert_allclose(p[3, :3], [0, 1, 2], atol=1e-12)  # translation: linear
    np.testing.assert_allclose(p[4], 0.0, atol=1e-12)  # held before
    np.testing.assert_allclose(p[5], [-1, 0, 1, 0, 1, 2], atol=1e-12)  # held after
    # between samples: the geodesic midpoint R0 sqrtm(R0^T R1), translations linear
    import scipy.linalg

    r0, r1 = _euler(np.array([[0, 0, 0, 0, 0, 0], [1, 2, 3, 4, 5, 6]], dtype=float))
    mid = r0 @ np.real(scipy.linalg.sqrtm(r0.T @ r1))
    rot, d = m.rotations_translations([0.5])
    np.testing.assert_allclose(rot[0], mid, atol=1e-12)
    np.testing.assert_allclose(d[0], [0.5, 1, 1.5], atol=1e-12)


def test_replay_zero_at_start_composes_offset_and_scale(tmp_path):
    write_csv(tmp_path / "trace.csv", TRACE)
    m = motion_of(
        [
            {
                "type": "replay",
                "file": str(tmp_path / "trace.csv"),
                "time_offset_s": 1.0,
                "zero_at_start": True,
            }
        ]
    )
    rot, d = m.rotations_translations([0.0, 2.0])
    np.testing.assert_allclose(rot[0], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(d[0], 0.0, atol=1e-12)
    # T(3) T(1)^-1 by hand: R = R3 R1^T, d = d3 - R d1
    r1, r3 = _euler(np.array([[1, 2, 3, 4, 5, 6], [-1, 0, 1, 0, 1, 2]], dtype=float))
    want_r = r3 @ r1.T
    np.testing.assert_allclose(rot[1], want_r, atol=1e-12)
    np.testing.assert_allclose(d[1], np.array([-1, 0, 1]) - want_r @ [1, 2, 3], atol=1e-12)
    # scale: the same axis, twice the angle and translation
    m2 = motion_of([{"type": "replay", "file": "trace.csv", "scale": 2.0}], base_dir=tmp_path)
    rot2, d2 = m2.rotations_translations([1.0])
    np.testing.assert_allclose(
        rot2[0],
        r1_sq := _euler([[0, 0, 0, 4, 5, 6]])[0] @ _euler([[0, 0, 0, 4, 5, 6]])[0],
        atol=1e-12,
    )
    np.testing.assert_allclose(d2[0], [2, 4, 6], atol=1e-12)
    del r1_sq
    m = motion_of(
        [{"type": "replay", "file": "trace.csv", "interpolation": "pchip"}], base_dir=tmp_path
    )
    np.testing.assert_allclose(
        m.parameters([0.0, 1.0, 3.0, 9.0])[1:],
        [[1, 2, 3, 4, 5, 6], [-1, 0, 1, 0, 1, 2], [-1, 0, 1, 0, 1, 2]],
        atol=1e-12,
    )


def test_replay_zero_at_start_5_degree_shake_composes_exactly(tmp_path):
    """A 5-degree shake about the head's own axis, from a tilted start pose, comes back exactly.

    The head (tilted by R0, its centre at d0) turns about its own vertical
    axis through its centre: R(t) = R0 Rz(a), d(t) = d0, so the motion since
    t = 0 is R_rel = R0 Rz(a) R0^T, d_rel = d0 - R_rel d0. Subtracting Euler
    angles (what zero_at_start did before) is 0.075 degrees off at the peak.
    """
    t = np.linspace(0.0, 2.0, 201)
    shake = 5.0 * np.sin(np.pi * t / 2.0)
    start_r = _euler([[0, 0, 0, 8.0, -6.0, 3.0]])[0]
    start_d = np.array([4.0, -60.0, 30.0])
    rows = []
    for ang in shake:
        c, s = np.cos(np.radians(ang)), np.sin(np.radians(ang))
        rows.append((start_r @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]), start_d))
    from scipy.spatial.transform import Rotation

    params = np.array(
        [[*d, *Rotation.from_matrix(r).as_euler("xyz", degrees=True)] for r, d in rows]
    )
    write_trace_csv(tmp_path / "shake.csv", t, params, decimals=9)
    m = motion_of(
        [{"type": "replay", "file": "shake.csv", "zero_at_start": True}], base_dir=tmp_path
    )
    rot, d = m.rotations_translations(t[::20])
    for k, ang in enumerate(shake[::20]):
        c, s = np.cos(np.radians(ang)), np.sin(np.radians(ang))
        want = start_r @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ start_r.T
        np.testing.assert_allclose(rot[k], want, atol=1e-8)
        np.testing.assert_allclose(d[k], start_d - want @ start_d, atol=1e-6)
    old = params - params[0]  # the Euler subtraction
    old_rot = Rotation.from_euler("xyz", old[100, 3:], degrees=True)
    err_deg = np.degrees((old_rot.inv() * Rotation.from_matrix(rot[5])).magnitude())
    assert err_deg > 0.05
    assert np.linalg.norm(old[100, :3] - d[5]) > 1.0


def test_trace_csv_round_trip(tmp_path):
    t = np.linspace(0, 2, 21)
    params = np.column_stack([np.sin(t + k) for k in range(6)])
    write_trace_csv(tmp_path / "out.csv", t, params)
    t2, p2 = read_trace_csv(tmp_path / "out.csv")
    np.testing.assert_allclose(t2, t, atol=1e-6)
    np.testing.assert_allclose(p2, params, atol=1e-6)


def test_example_trace_is_small_and_valid():
    path = REPO / "scenarios" / "traces" / "example_trace.csv"
    assert path.stat().st_size < 200_000
    t, p = read_trace_csv(path)
    assert t.size > 1000 and t[0] == 0.0
    np.testing.assert_array_equal(p[0], 0.0)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg\n0,0,0,0,0,0\n1,0,0,0,0,0\n", "rz_deg"),
        ("t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\nnan,0,0,0,0,0,0\n", "line 3"),
        ("t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n1,0,x,0,0,0,0\n", "line 3"),
        (
            "t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n1,0,0,0,0,0,0\n"
            "0.5,0,0,0,0,0,0\n",
            "line 4.*increasing",
        ),
        ("t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n", "at least two samples"),
        ("", "empty"),
    ],
)
def test_bad_trace_raises_naming_file(tmp_path, text, match):
    write_csv(tmp_path / "bad.csv", text)
    with pytest.raises(MrisimInputError, match=rf"motion\[0\].file: .*bad\.csv.*{match}"):
        motion_of([{"type": "replay", "file": "bad.csv"}], base_dir=tmp_path)


def test_missing_trace_file(tmp_path):
    with pytest.raises(MrisimInputError, match=r"motion\[1\].file: .*nowhere\.csv.*not found"):
        motion_of([{"type": "still"}, {"type": "replay", "file": "nowhere.csv"}], base_dir=tmp_path)


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "item",
    [
        {"type": "nod", "onset_s": 0, "duration_s": 1, "amplitude_deg": 2, "amplitud_deg": 1},
        {"type": "nod", "onset_s": 0, "duration_s": -1, "amplitude_deg": 2},
        {"type": "nod", "onset_s": 0, "duration_s": 0, "amplitude_deg": 2},
        {"type": "nod", "onset_s": -1, "duration_s": 1, "amplitude_deg": 2},
        {"type": "nod", "onset_s": 0, "duration_s": 1},
        {"type": "shake", "onset_s": 0, "duration_s": 1, "amplitude_deg": 2, "axis": [0, 0, 0]},
        {"type": "shake", "onset_s": 0, "duration_s": 1, "amplitude_deg": 2, "axis": "w"},
        {"type": "step", "onset_s": 1, "rot_deg": [1, 2]},
        {"type": "step", "onset_s": 1, "ramp_s": -0.1},
        {"type": "drift", "onset_s": 2, "until_s": 1},
        {"type": "sinusoid", "frequency_hz": 0},
        {"type": "sinusoid", "frequency_hz": float("nan")},
        {"type": "smooth_random", "bandwidth_hz": 0},
        {"type": "smooth_random", "bandwidth_hz": 1, "rms_deg": -1},
        {"type": "smooth_random", "bandwidth_hz": 1, "rms_mm": [1, -1, 0]},
        {"type": "smooth_random", "bandwidth_hz": 1, "still_periods_s": [[3, 2]]},
        {"type": "replay"},
        {"type": "replay", "file": "a.csv", "interpolation": "cubic"},
        {"type": "wobble"},
        {"onset_s": 1},
    ],
)
def test_invalid_components_rejected(item):
    with pytest.raises(ValidationError):
        ADAPTER.validate_python([item])


def test_build_rejects_bad_duration():
    with pytest.raises(MrisimInputError, match="duration_s"):
        build_motion([], duration_s=0.0, rng=np.random.default_rng(0))


def test_embeds_in_a_scenario_model_from_yaml():
    class Scenario(BaseModel):
        model_config = ConfigDict(extra="forbid")
        motion: list[MotionComponent] = Field(default_factory=list)

    text = """
motion:
  - type: nod
    onset_s: 1.0
    duration_s: 2.0
    amplitude_deg: 3.0
    translation_mm: [0, 1.5, 0]
  - type: smooth_random
    rms_deg: 0.2
    bandwidth_hz: 0.5
    still_periods_s: [[0, 1], [4, 6]]
"""
    sc = Scenario.model_validate(yaml.safe_load(text))
    assert [c.type for c in sc.motion] == ["nod", "smooth_random"]
    again = Scenario.model_validate(sc.model_dump())  # round trip through plain data
    assert again == sc
    with pytest.raises(ValidationError, match="motion.0.nod.amplitude_deg"):
        Scenario.model_validate({"motion": [{"type": "nod", "onset_s": 0, "duration_s": 1}]})


# --------------------------------------------------------------------------- volunteer-like


def test_volunteer_trace_deterministic_with_still_gaps():
    a = volunteer_trace(300.0, rng=np.random.default_rng(5))
    b = volunteer_trace(300.0, rng=np.random.default_rng(5))
    assert a == b and len(a) >= 5
    m = build_motion(a, duration_s=300.0, rng=np.random.default_rng(0))
    t = np.arange(0, 300, 0.05)
    speed = np.abs(np.diff(m.parameters(t), axis=0)).max(axis=1)
    still_fraction = np.mean(speed < 1e-12)
    assert 0.5 < still_fraction < 0.99
    np.testing.assert_array_equal(m.parameters([0.0]), 0.0)
