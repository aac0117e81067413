"""Tests for mrisim.study: MFT, criteria, feeding rule, static's jitter, study files, outputs.

References are hand computations on hand-built trajectories and the
closed-form covariance of the weighted least-squares fit, never the code under
test.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

import mrisim.study as study
from mrisim.errors import MrisimInputError
from mrisim.estimators import build_estimator
from mrisim.motion import build_motion
from mrisim.pose import Pose
from mrisim.study import (
    CRITERIA_COLUMNS,
    CriteriaSpec,
    convergence_times,
    criterion1_mae,
    criterion2_std,
    load_study,
    parse_study,
    predicted_observations,
    run_study,
    segment_motion,
    study_settings,
    subsample_trace,
    track,
)
from mrisim.tracking import TrackerConfig, TrackerSample, TrackerSetup, simulate_tracking

# --------------------------------------------------------------------------- helpers


def _rot_z(angle_deg: np.ndarray) -> np.ndarray:
    angles = np.asarray(angle_deg, dtype=float).reshape(-1, 1)
    return Rotation.from_euler("z", angles, degrees=True).as_matrix().reshape(-1, 3, 3)


def _tiny_study(tmp_path: Path, **over) -> Path:
    data = {
        "name": "tiny",
        "seed": 5,
        "duration_s": 12.0,
        "sample_period_ms": 20.0,
        "tracker": {"sigma_mm": 0.1, "sigma_vectors": 0.01},
        "traces": [
            {
                "name": "nod",
                "motion": [
                    {
                        "type": "nod",
                        "axis": "x",
                        "onset_s": 4.0,
                        "duration_s": 1.0,
                        "amplitude_deg": 1.5,
                        "translation_mm": [0.0, 0.8, 0.0],
                    },
                ],
            }
        ],
        "references": ["static"],
        "sweeps": [{"estimator": "ukf", "param": "nu", "values": [1e-6, 1e-2]}],
        "tracking_plots": {"ukf": [1e-6, 1e-2]},
        "criteria": {"warmup_s": 1.0, "settle_s": 1.0, "min_still_s": 1.0},
    }
    data.update(over)
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


# --------------------------------------------------------------------------- MFT


def test_segment_motion_against_a_hand_built_trajectory():
    t = np.arange(201) * 0.1  # 0 .. 20 s
    angle = np.zeros_like(t)
    angle[(t > 5.0 - 1e-9) & (t < 6.0 + 1e-9)] = np.linspace(0.0, 1.0, 11)  # ramp 5-6 s
    angle[(t > 6.0) & (t < 6.5 + 1e-9)] = 1.0  # a 0.5 s pause: part of the movement
    ramp2 = (t > 6.5 - 1e-9) & (t < 7.0 + 1e-9)
    angle[ramp2] = np.linspace(1.0, 2.0, ramp2.sum())
    angle[t > 7.0 + 1e-9] = 2.0
    d = np.zeros((t.size, 3))
    d[t >= 15.0 - 1e-9, 0] = np.minimum((t[t >= 15.0 - 1e-9] - 15.0) * 1.0, 0.5)  # 15-15.5 s
    crit = CriteriaSpec(settle_s=2.0, warmup_s=1.0, min_still_s=1.0)
    seg = segment_motion(t, _rot_z(angle), d, crit)

    # Hand: a sample moves if an interval next to it moves; samples 50..70 (5.0-7.0 s,
    # the pause included) and 150..155 (15.0-15.5 s) move.
    moving = np.zeros(t.size, bool)
    moving[50:71] = True
    moving[150:156] = True
    np.testing.assert_array_equal(seg.moving, moving)
    assert seg.movements == [(50, 71), (150, 156)]
    assert seg.still_after == [(71, 150), (156, 201)]
    # MFT: 1.0-4.9 s (after the warm-up, before the first movement), 9.0-14.9 s
    # (2 s after the movement that ends at 7.0 s) and 17.5-20 s.
    mft = np.zeros(t.size, bool)
    mft[10:50] = True
    mft[90:150] = True
    mft[175:201] = True
    np.testing.assert_array_equal(seg.mft, mft)
    assert seg.mft_segments == [(10, 50), (90, 150), (175, 201)]


def test_segment_motion_speed_thresholds():
    t = np.arange(101) * 0.1
    d = np.zeros((t.size, 3))
    d[:, 1] = 0.004 * t  # 0.004 mm/s: still under 0.01 mm/s, moving under 0.001 mm/s
    rot = _rot_z(np.zeros(t.size))
    slow = segment_motion(t, rot, d, CriteriaSpec(warmup_s=0.0))
    assert slow.mft.all() and not slow.movements
    strict = segment_motion(t, rot, d, CriteriaSpec(still_mm_per_s=0.001, warmup_s=0.0))
    assert strict.moving.all() and not strict.mft.any()


# --------------------------------------------------------------------------- criteria


def test_predicted_observations_match_the_pose_state_vector():
    rng = np.random.default_rng(0)
    b = rng.standard_normal((18, 12))
    rots = Rotation.random(4, random_state=1).as_matrix()
    ds = rng.standard_normal((4, 3))
    got = predicted_observations(rots, ds, b)
    for k in range(4):
        np.testing.assert_allclose(got[k], b @ Pose(rots[k], ds[k]).state_vector(), atol=1e-12)


def test_criterion1_by_hand():
    pred = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [0.0, 0.0]])
    meas = np.array([[1.5, np.nan], [2.0, 4.0], [9.0, 9.0], [1.0, 1.0]])
    mask = np.array([True, True, False, True])
    # |diffs| used: 0.5 (NaN dropped), 1.0, 0.0, 1.0, 1.0 -> 3.5 / 5
    assert criterion1_mae(pred, meas, mask) == pytest.approx(0.7)
    assert math.isnan(criterion1_mae(pred, meas, np.zeros(4, bool)))


def test_criterion2_by_hand():
    n = 6
    d = np.zeros((n, 3))
    d[:3, 0] = [1.0, 3.0, 2.0]  # segment 1: var(tx) = 2/3, others 0
    d[3:, 1] = [0.0, 0.0, 0.0]
    d[3:, 2] = [5.0, 7.0, 5.0]  # segment 2: var(tz) = 8/9
    angles = np.array([0.2, -0.2, 0.0, 0.0, 0.0, 0.0])  # segment 1: var(rz) = 0.08/3 deg^2
    rots = _rot_z(angles)
    std_mm, std_deg = criterion2_std(rots, d, [(0, 3), (3, 6)])
    assert std_mm == pytest.approx(0.5 * (math.sqrt(2 / 9) + math.sqrt(8 / 27)))
    assert std_deg == pytest.approx(0.5 * (math.sqrt(0.08 / 9) + 0.0), rel=1e-6)
    # single-sample segments do not count
    assert criterion2_std(rots, d, [(0, 3), (5, 6)])[0] == pytest.approx(math.sqrt(2 / 9))


def test_convergence_time_of_an_exponential_decay():
    t = np.arange(0, 10.0 + 1e-9, 0.01)
    n = t.size
    moving = t < 2.0 - 1e-9
    seg = study.Segmentation(
        moving=moving,
        mft=~moving,
        movements=[(0, 200)],
        still_after=[(200, n)],
        mft_segments=[(200, n)],
    )
    rot = _rot_z(np.zeros(n))
    d_ref = np.zeros((n, 3))
    d_hat = np.zeros((n, 3))
    d_hat[200:, 0] = 0.5 * np.exp(-(t[200:] - 2.0) / 1.0)
    crit = CriteriaSpec(convergence_tol_mm=0.2, convergence_tol_deg=0.2, convergence_smooth_s=0.0)
    (tau,) = convergence_times(t, rot, d_ref, rot, d_hat, seg, crit)
    expected = math.ceil(math.log(2.5) / 0.01 - 1e-9) * 0.01  # first sample with error <= 0.2
    assert tau == pytest.approx(expected, abs=1e-9)
    # an offset that never decays below the tolerance: not converged
    d_hat[200:, 1] = 0.3
    assert convergence_times(t, rot, d_ref, rot, d_hat, seg, crit) == [math.inf]


# --------------------------------------------------------------------------- feeding


class _Recorder:
    name = "recorder"

    def reset(self, setup: TrackerSetup) -> None:
        self.seen: list[float] = []
        self.log: list[tuple[float, tuple[float, ...]]] = []

    def update(self, sample: TrackerSample) -> None:
        self.seen.append(sample.t_s)

    def predict(self, t_s: float) -> Pose:
        self.log.append((t_s, tuple(self.seen)))
        return Pose.identity()


def test_track_feeds_only_arrived_samples():
    period, latency = 0.01, 0.025
    setup = TrackerSetup(np.eye(3), np.zeros((3, 0)), 0.1, 0.1, period, latency)
    t = np.arange(20) * period
    samples = [TrackerSample(float(s), float(s + latency), np.zeros(9)) for s in t]
    est = _Recorder()
    rot, d, step_ms = track(est, setup, samples, t)
    assert rot.shape == (20, 3, 3) and d.shape == (20, 3) and step_ms.shape == (20,)
    for k, (t_pred, seen) in enumerate(est.log):
        assert t_pred == pytest.approx(t[k])
        # hand: sample j has arrived at t_k when j * 0.01 + 0.025 <= k * 0.01, i.e. j <= k - 2.5
        assert seen == tuple(t[: max(0, k - 2)])


def test_track_with_latency_one_period_predicts_one_sample_ahead():
    period = 0.02
    setup = TrackerSetup(np.eye(3), np.zeros((3, 0)), 0.1, 0.1, period, period)
    t = np.arange(5) * period
    samples = [TrackerSample(float(s), float(s + period), np.zeros(9)) for s in t]
    est = _Recorder()
    track(est, setup, samples, t)
    assert [len(seen) for _, seen in est.log] == [0, 1, 2, 3, 4]


# --------------------------------------------------------------------------- static jitter


def test_static_criterion2_on_still_data_matches_the_least_squares_covariance():
    """Static's spread = the propagated noise: Cov x = (B^T S^-1 B)^-1, R to first order."""
    config = TrackerConfig(
        sigma_points_mm=0.1,
        sigma_vectors=0.02,
        period_s=0.02,
        latency_s=0.02,
        reference="geometry",
    )
    motion = build_motion([], duration_s=60.0, rng=np.random.default_rng(0))
    setup, samples = simulate_tracking(motion, config, 60.0, np.random.default_rng(7))
    t = np.array([s.t_s for s in samples])
    rot, d, _ = track(build_estimator("static"), setup, samples, t)
    n = t.size
    std_mm, std_deg = criterion2_std(rot[1:], d[1:], [(0, n - 1)])

    b = setup.observation_matrix
    s_inv = np.diag(1.0 / setup.noise_sigma**2)
    cov = np.linalg.inv(b.T @ s_inv @ b)
    expected_mm = math.sqrt(np.mean(np.diag(cov)[9:]))
    # The projection of I + E onto SO(3) is I + (E - E^T) / 2 to first order, so the
    # rotation vector is w = vee((E - E^T) / 2); E = reshape(x[:9], order="F").
    j = np.zeros((3, 9))
    idx = lambda i, k: 3 * k + i  # noqa: E731 - column-major position of R[i, k]
    for row, (i, k) in enumerate([(2, 1), (0, 2), (1, 0)]):
        j[row, idx(i, k)] += 0.5
        j[row, idx(k, i)] -= 0.5
    cov_w = j @ cov[:9, :9] @ j.T
    expected_deg = math.degrees(math.sqrt(np.mean(np.diag(cov_w))))
    assert std_mm == pytest.approx(expected_mm, rel=0.05)
    assert std_deg == pytest.approx(expected_deg, rel=0.05)


# --------------------------------------------------------------------------- study files


def test_study_file_values_expand_and_settings_are_ordered(tmp_path):
    path = _tiny_study(
        tmp_path,
        sweeps=[
            {"estimator": "ukf", "param": "nu", "values": {"logspace": [-4, -2, 3]}},
            {
                "estimator": "kalman_cv",
                "name": "kcv",
                "param": "accel_psd_translation_mm2_s3",
                "values": [1e-3],
                "params": {"accel_psd_rotation_rad2_s3": 1e-4},
            },
        ],
        tracking_plots={"ukf": [1e-3]},
    )
    spec = load_study(path)
    assert spec.sweeps[0].values == [1e-4, 1e-3, 1e-2]
    settings = study_settings(spec)
    assert [(s.label, s.value_text) for s in settings] == [
        ("static", ""),
        ("ukf", "1e-4"),
        ("ukf", "1e-3"),
        ("ukf", "1e-2"),
        ("kcv", "1e-3"),
    ]
    assert settings[2].params == {"nu": 1e-3}
    assert settings[4].params == {
        "accel_psd_rotation_rad2_s3": 1e-4,
        "accel_psd_translation_mm2_s3": 1e-3,
    }
    assert spec.latency_s == pytest.approx(0.02)


def test_the_committed_study_files_are_valid():
    root = Path(__file__).parents[1] / "scenarios"
    spec = load_study(root / "studies" / "paper_fig1.yaml")  # what mrisim figures runs
    settings = study_settings(spec)
    hankel = [s for s in settings if s.label == "hankel"]
    assert [s.value for s in hankel] == [10, 20, 30, 40, 60, 80, 100]
    assert {s.predict_every for s in settings} == {1}
    assert [s.label for s in settings].count("ukf") == 11 and settings[0].label == "static"
    full = load_study(root / "studies_full" / "paper_fig1_full.yaml")  # all ten windows
    settings = study_settings(full)
    assert [s.value for s in settings if s.label == "hankel"] == list(range(10, 101, 10))
    assert {s.predict_every for s in settings} == {1}
    assert full.duration_s == spec.duration_s == 100.0


@pytest.mark.parametrize(
    ("over", "needle"),
    [
        ({"colour": "red"}, "colour: unknown key"),
        ({"tracking_plots": {"ukf": [0.5]}}, "tracking_plots"),
        ({"tracking_plots": {"hankel": [10]}}, "not a sweep"),
        (
            {
                "sweeps": [{"estimator": "ukf", "param": "nu", "values": [-1.0]}],
                "tracking_plots": {},
            },
            "sweeps[0].values[0]",
        ),
        (
            {"sweeps": [{"estimator": "nope", "param": "x", "values": [1]}], "tracking_plots": {}},
            "unknown estimator",
        ),
        ({"tracker": {"period_ms": 5.0}}, "sample_period_ms"),
        ({"sample_period_ms": -1.0}, "sample_period_ms"),
        (
            {"sweeps": [{"estimator": "ukf", "param": "nu", "values": {"logspace": [1, 2]}}]},
            "logspace",
        ),
    ],
)
def test_bad_study_file_is_one_line_naming_file_and_field(tmp_path, over, needle):
    path = _tiny_study(tmp_path, **over)
    out = tmp_path / "out"
    with pytest.raises(MrisimInputError) as err:
        run_study(path, out_dir=out, progress=False)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg and needle in msg
    assert not out.exists() and list(tmp_path.iterdir()) == [path]


def test_missing_trace_file_and_non_mapping(tmp_path):
    path = _tiny_study(
        tmp_path,
        traces=[{"name": "r", "motion": [{"type": "replay", "file": "nope.csv"}]}],
        tracking_plots={},
    )
    with pytest.raises(MrisimInputError, match=r"traces\[0\]\.motion\[0\]\.file"):
        run_study(path, out_dir=tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()
    with pytest.raises(MrisimInputError, match="YAML mapping"):
        parse_study([1, 2], source="x.yaml")
    with pytest.raises(MrisimInputError, match="not found"):
        load_study(tmp_path / "absent.yaml")


# --------------------------------------------------------------------------- run_study


def test_run_study_writes_tables_and_figures(tmp_path):
    path = _tiny_study(tmp_path)
    out = tmp_path / "out"
    summary = run_study(path, out_dir=out, workers=1, progress=False)
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "README_section.md",
        "criteria.csv",
        "criteria.json",
        "tracking_nod_ukf.png",
        "tradeoff.png",
    ]
    with (out / "criteria.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == CRITERIA_COLUMNS
    assert [(r["estimator"], r["value"]) for r in rows] == [
        ("static", ""),
        ("ukf", "1e-06"),
        ("ukf", "0.01"),
    ]
    for r in rows:
        assert float(r["crit1_mae_mm"]) > 0.0 and float(r["crit2_std_mm"]) > 0.0
    static = rows[0]
    # static's convergence: a one-sample fit settles at once
    assert float(static["convergence_s"]) == 0.0
    # the slow UKF smooths more than static and lags more during the movement
    assert float(rows[1]["crit2_std_mm"]) < float(static["crit2_std_mm"])
    assert float(rows[1]["motion_trans_err_mm"]) > float(rows[2]["motion_trans_err_mm"])
    data = json.loads((out / "criteria.json").read_text())
    assert data["settings"] == 3 and data["traces"]["nod"]["movements_s"][0][0] == 4.0
    assert summary["study"] == "tiny" and summary["settings_per_s"] > 0


def _tiny_trace(tmp_path: Path):
    spec = load_study(_tiny_study(tmp_path))
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed).spawn(1)[0])
    return spec, study._simulate_trace(spec, 0, rng)


def test_subsample_trace_keeps_the_full_traces_masks(tmp_path):
    _, data = _tiny_trace(tmp_path)
    sub = subsample_trace(data, 4)
    assert subsample_trace(data, 1) is data
    np.testing.assert_array_equal(sub.t_s, data.t_s[::4])
    np.testing.assert_array_equal(sub.y, data.y[::4])
    np.testing.assert_array_equal(sub.seg.mft, data.seg.mft[::4])
    np.testing.assert_array_equal(sub.seg.moving, data.seg.moving[::4])
    # the one nod (4-5 s) is still one movement, starting at the first kept moving sample
    assert len(sub.seg.movements) == len(data.seg.movements) == 1
    (a, b), (a_full, b_full) = sub.seg.movements[0], data.seg.movements[0]
    assert 4 * a >= a_full and 4 * (a - 1) < a_full and 4 * (b - 1) < b_full
    assert sub.seg.still_after[0] == (b, sub.t_s.size)
    assert sum(e - s for s, e in sub.seg.mft_segments) == int(sub.seg.mft.sum())


def test_predict_every_predicts_at_the_kept_times_from_every_sample(tmp_path):
    spec, data = _tiny_trace(tmp_path)
    samples = [
        TrackerSample(float(t), float(t + data.setup.latency_s), data.y[i])
        for i, t in enumerate(data.t_s)
    ]
    # static and the UKF keep no solver state across predictions: a 1-in-3
    # prediction is the every-sample prediction at the same time
    for kind, params in [("static", {}), ("ukf", {"nu": 1e-4})]:
        full = track(build_estimator(kind, params), data.setup, samples, data.t_s)
        every3 = track(build_estimator(kind, params), data.setup, samples, data.t_s[::3])
        np.testing.assert_allclose(every3[0], full[0][::3], atol=1e-12)
        np.testing.assert_allclose(every3[1], full[1][::3], atol=1e-12)
    out = tmp_path / "out"
    summary = run_study(
        _tiny_study(tmp_path, predict_every=3), out_dir=out, workers=1, progress=False
    )
    rot, d, _ = track(build_estimator("static", {}), data.setup, samples, data.t_s)
    rows = 3 * data.setup.n_points  # criterion 1 is over the point rows
    pred = predicted_observations(rot, d, data.setup.observation_matrix)[::3, :rows]
    hand = criterion1_mae(pred, data.y[::3, :rows], data.seg.mft[::3])
    static = next(r for r in summary["rows"] if r["estimator"] == "static")
    assert static["crit1_mae_mm"] == pytest.approx(hand, rel=1e-12)
    assert static["predict_every"] == 3 and static["n_scored"] == data.t_s[::3].size
    assert (
        "static, ukf: predicted and scored at one sample in 3 (60 ms apart"
        in (out / "README_section.md").read_text()
    )


def test_a_sweep_can_predict_less_often_than_the_references(tmp_path):
    sweeps = [{"estimator": "ukf", "param": "nu", "values": [1e-6, 1e-2], "predict_every": 4}]
    path = _tiny_study(tmp_path, sweeps=sweeps)
    spec = load_study(path)
    assert [s.predict_every for s in study_settings(spec)] == [1, 4, 4]
    out = tmp_path / "out"
    summary = run_study(path, out_dir=out, workers=1, progress=False)
    n = summary["traces"]["nod"]["n_samples"]
    assert [r["n_scored"] for r in summary["rows"]] == [n, len(range(0, n, 4)), len(range(0, n, 4))]
    assert (out / "tracking_nod_ukf.png").stat().st_size > 0
    assert "ukf: predicted and scored at one sample in 4" in (out / "README_section.md").read_text()


def test_run_study_is_atomic(tmp_path, monkeypatch):
    path = _tiny_study(
        tmp_path, sweeps=[{"estimator": "ukf", "param": "nu", "values": [1e-2]}], tracking_plots={}
    )
    out = tmp_path / "out"
    run_study(path, out_dir=out, workers=2, progress=False)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def fail(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(study, "_tradeoff_figure", fail)
    with pytest.raises(RuntimeError, match="disk full"):
        run_study(path, out_dir=out, workers=1, progress=False)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "tiny.yaml"]


def test_study_command_line(tmp_path, capsys):
    from mrisim.cli import main

    out = tmp_path / "out"
    path = _tiny_study(tmp_path)
    assert main(["study", str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert (out / "criteria.csv").is_file() and (out / "tradeoff.png").is_file()
    bad = _tiny_study(tmp_path, duration_s=-1.0)
    assert main(["study", str(bad), "--out", str(tmp_path / "never"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "duration_s" in err[0]
    assert not (tmp_path / "never").exists()
    assert main(["study", str(path), "--workers", "0"]) == 2
