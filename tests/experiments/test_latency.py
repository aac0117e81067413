"""The latency study: one pass equals one feed per latency; the no-regret check; bad files."""

from __future__ import annotations

import numpy as np
import pytest

from mrisim.errors import MrisimInputError
from mrisim.estimators import EstimatorSpec, build_estimator
from mrisim.estimators.feed import track
from mrisim.experiments.latency.report import no_regret
from mrisim.experiments.latency.run import LatencyTrace, track_latencies
from mrisim.experiments.latency.spec import load_latency
from mrisim.experiments.traces import tracker_samples
from mrisim.motion.components import NodMotion
from mrisim.motion.model import build_motion
from mrisim.run.metrics import pose_errors
from mrisim.tracker.model import TrackerConfig, simulate_tracking


@pytest.mark.parametrize("period_s", [0.005, 0.0125])
@pytest.mark.parametrize("kind", ["ukf", "imm"])
def test_one_pass_equals_the_feed_at_each_latency(kind: str, period_s: float) -> None:
    motion = build_motion(
        [NodMotion(axis="z", onset_s=0.1, duration_s=0.4, amplitude_deg=3.0)],
        duration_s=0.6,
        rng=np.random.default_rng(0),
    )
    setup, samples = simulate_tracking(
        motion, TrackerConfig(period_s=period_s, latency_s=0.0), 0.6, np.random.default_rng(1)
    )
    t_s = np.array([s.t_s for s in samples])
    y = np.array([s.y for s in samples])
    m = np.arange(20, 121)
    spokes = m * 0.005
    rot, d = motion.rotations_translations(spokes)
    trace = LatencyTrace(
        setup=setup, t_s=t_s, y=y, spoke_index=m, spokes_s=spokes, rot_true=rot, d_true=d
    )
    lats = [0.005, 0.02, 0.06]
    spec = EstimatorSpec.model_validate(kind)
    got = track_latencies(spec, None, trace, lats, 1)
    for j, lat in enumerate(lats):
        delivered = tracker_samples(t_s, y, lat)  # the feeding rule, samples L late
        r_hat, d_hat, _ = track(build_estimator(spec), setup, delivered, spokes)
        r_err, t_err = pose_errors(r_hat, d_hat, rot, d)
        assert got.rot_deg[j] == pytest.approx(float(np.mean(r_err)), rel=1e-9)
        assert got.trans_mm[j] == pytest.approx(float(np.mean(t_err)), rel=1e-9)


def test_no_regret_by_hand() -> None:
    rows = []
    for est, (rot, tr) in {"a": (1.0, 2.0), "b": (1.04, 1.0), "c": (3.0, 1.5)}.items():
        rows.append(
            {
                "tracker": "t",
                "trace": "x",
                "role": "recording",
                "estimator": est,
                "latency_spokes": 1,
                "rot_err_mean_deg": rot,
                "trans_err_mean_mm": tr,
            }
        )
        rows.append(
            {
                "tracker": "t",
                "trace": "tuned",
                "role": "tuning",
                "estimator": est,
                "latency_spokes": 1,
                "rot_err_mean_deg": 9.0,
                "trans_err_mean_mm": 9.0,
            }
        )
    out = no_regret(rows)
    assert out["cells"] == 2  # the tuning recording takes no part
    assert out["meets_target"] == ["b"]
    assert out["worst"]["a"]["ratio"] == pytest.approx(2.0)
    assert out["wins"] == {"a": 1, "b": 1, "c": 0}
    assert out["missed"] == {"a": 1, "b": 0, "c": 2}  # a: translation 2x; c: 3x and 1.5x


def test_a_cell_is_met_within_10_percent_or_0_005_of_the_best() -> None:
    base = {"tracker": "t", "trace": "x", "role": "recording", "latency_spokes": 1}
    values = {  # rotation deg, translation mm; the bests are 0.001 deg and 1.0 mm
        "best": (0.001, 1.0),
        "near": (0.0059, 1.0999),  # 5.9x the best rotation but 0.0049 deg off; 9.99% off
        "far": (0.0061, 1.1051),  # 0.0051 deg off; 10.5% and 0.105 mm off
    }
    rows = [
        {**base, "estimator": e, "rot_err_mean_deg": r, "trans_err_mean_mm": t}
        for e, (r, t) in values.items()
    ]
    out = no_regret(rows)
    assert out["missed"] == {"best": 0, "near": 0, "far": 2}
    assert out["meets_target"] == ["best", "near"]
    assert out["worst"]["near"]["ratio"] == pytest.approx(5.9)


def test_a_failed_cell_is_the_worst_ratio() -> None:
    """A NaN mean (a non-finite prediction) counts as infinitely worse, never as a win."""
    base = {"tracker": "t", "trace": "x", "role": "recording", "latency_spokes": 1}
    rows = [
        {**base, "estimator": "a", "rot_err_mean_deg": 1.0, "trans_err_mean_mm": 1.0},
        {**base, "estimator": "b", "rot_err_mean_deg": float("nan"), "trans_err_mean_mm": 1.0},
    ]
    out = no_regret(rows)
    assert out["worst"]["b"]["ratio"] == float("inf")
    assert out["meets_target"] == ["a"]
    assert out["wins"] == {"a": 2, "b": 0}  # rotation, and the translation tie (first listed)


_STUDY = (
    "name: bad\nduration_s: 5\nspoke_ms: 5\nlatencies_spokes: [1, 4]\n"
    "trackers: [{name: t, tracker: {period_ms: 5}}]\n"
    "recordings: [{name: r1, motion: []}, {name: r2, motion: []}]\n"
    "tune_on: r1\n"
)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("estimators: [static, kalman_cv]\nreference: nope\n", "reference 'nope'"),
        ("estimators: [kalman_cv]\n", "reference 'static'"),
        ("estimators: [static]\nwarmup_s: 0.01\n", "warmup_s"),
    ],
)
def test_bad_reference_and_warmup_are_refused(tmp_path, extra: str, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(_STUDY + extra)
    with pytest.raises(MrisimInputError, match=message):
        load_latency(path)


def test_any_estimator_may_be_the_reference(tmp_path) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text(_STUDY + "estimators: [kalman_cv]\nreference: kalman_cv\n")
    assert load_latency(path).reference == "kalman_cv"


def test_tune_on_must_be_a_recording(tmp_path) -> None:
    text = (
        "name: bad\nduration_s: 5\nspoke_ms: 5\nlatencies_spokes: [1]\n"
        "trackers: [{name: t, tracker: {period_ms: 5}}]\n"
        "recordings: [{name: r1, motion: []}, {name: r2, motion: []}]\n"
        "tune_on: nope\nestimators: [static]\n"
    )
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(MrisimInputError, match="tune_on"):
        load_latency(path)


def test_committed_study_file_is_valid() -> None:
    spec = load_latency("scenarios/latency/latency.yaml")
    assert spec.tune_on in [r.name for r in spec.recordings]
    assert len(spec.recordings) >= 3
