"""Tests for running a study: the feeding rule, subsampling, run_study's outputs, the CLI,
a dask.distributed cluster, and a movement that runs to the end of a trace."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from study_helpers import criteria_without_timing, tiny_study

import mrisim.experiments.runner as runner
import mrisim.experiments.study.run as study_run
from mrisim.estimators import build_estimator
from mrisim.estimators.feed import track
from mrisim.experiments.study import (
    CRITERIA_COLUMNS,
    criterion1_mae,
    load_study,
    plot_window,
    predicted_observations,
    run_study,
    simulate_trace,
    study_variants,
    subsample_trace,
    tracker_samples,
)
from mrisim.geometry.pose import Pose
from mrisim.tracker.samples import TrackerSample, TrackerSetup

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


# --------------------------------------------------------------------------- run_study


def test_run_study_writes_tables_and_figures(tmp_path):
    path = tiny_study(tmp_path)
    out = tmp_path / "out"
    summary = run_study(path, out_dir=out, workers=1, progress=False)
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        ".mrisim-output.json",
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


def test_rows_are_keyed_by_trace_label_and_value_in_the_files_order(tmp_path, monkeypatch):
    """Two traces, jobs finishing in the reverse order: each row is its own job's."""
    nod = {"type": "nod", "axis": "x", "onset_s": 4.0, "duration_s": 1.0, "amplitude_deg": 1.5}
    traces = [
        {"name": "nod", "motion": [nod]},
        {"name": "still", "motion": []},
    ]
    path = tiny_study(tmp_path, traces=traces, tracking_plots={})
    summary = run_study(path, out_dir=tmp_path / "out", workers=1, progress=False)
    keys = [(r["trace"], r["estimator"], r["value"]) for r in summary["rows"]]
    assert keys == [
        (t, label, value)
        for t in ("nod", "still")
        for label, value in [("static", None), ("ukf", 1e-6), ("ukf", 1e-2)]
    ]
    # the still trace has no movement: no motion error, no convergence time
    still = [r for r in summary["rows"] if r["trace"] == "still"]
    assert all(
        math.isnan(r["motion_rot_err_deg"]) and math.isnan(r["convergence_s"]) for r in still
    )
    assert all(r["motion_rot_err_deg"] > 0 for r in summary["rows"] if r["trace"] == "nod")

    parallel_map = runner.parallel_map
    finished = []

    def reversed_map(fn, jobs, **kwargs):
        done = list(parallel_map(fn, jobs, **kwargs))[::-1]
        finished.extend(key for key, _ in done)
        yield from done

    monkeypatch.setattr(runner, "parallel_map", reversed_map)
    again = tmp_path / "again"
    run_study(path, out_dir=again, workers=1, progress=False)
    assert finished[0] == ("still", "ukf", 1e-2) and finished[-1] == ("nod", "static", None)
    assert criteria_without_timing(again / "criteria.csv") == criteria_without_timing(
        tmp_path / "out" / "criteria.csv"
    )


def _tiny_trace(tmp_path):
    spec = load_study(tiny_study(tmp_path))
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed).spawn(1)[0])
    return spec, simulate_trace(spec, 0, rng)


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
    samples = tracker_samples(data.t_s, data.y, data.setup.latency_s)
    # static and the UKF keep no solver state across predictions: a 1-in-3
    # prediction is the every-sample prediction at the same time
    for kind, params in [("static", {}), ("ukf", {"nu": 1e-4})]:
        full = track(build_estimator(kind, params), data.setup, samples, data.t_s)
        every3 = track(build_estimator(kind, params), data.setup, samples, data.t_s[::3])
        np.testing.assert_allclose(every3[0], full[0][::3], atol=1e-12)
        np.testing.assert_allclose(every3[1], full[1][::3], atol=1e-12)
    out = tmp_path / "out"
    summary = run_study(
        tiny_study(tmp_path, predict_every=3), out_dir=out, workers=1, progress=False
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
    path = tiny_study(tmp_path, sweeps=sweeps)
    spec = load_study(path)
    assert [v.predict_every for v in study_variants(spec)] == [1, 4, 4]
    out = tmp_path / "out"
    summary = run_study(path, out_dir=out, workers=1, progress=False)
    n = summary["traces"]["nod"]["n_samples"]
    assert [r["n_scored"] for r in summary["rows"]] == [n, len(range(0, n, 4)), len(range(0, n, 4))]
    assert (out / "tracking_nod_ukf.png").stat().st_size > 0
    assert "ukf: predicted and scored at one sample in 4" in (out / "README_section.md").read_text()


def test_run_study_is_atomic(tmp_path, monkeypatch):
    path = tiny_study(
        tmp_path, sweeps=[{"estimator": "ukf", "param": "nu", "values": [1e-2]}], tracking_plots={}
    )
    out = tmp_path / "out"
    run_study(path, out_dir=out, workers=2, progress=False)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def fail(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(study_run, "tradeoff_figure", fail)
    with pytest.raises(RuntimeError, match="disk full"):
        run_study(path, out_dir=out, workers=1, progress=False)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "tiny.yaml"]


def test_a_movement_running_to_the_end_of_a_trace_is_plotted(tmp_path):
    """The plotted movement may have no still time after it (it used to raise IndexError)."""
    late = {"type": "nod", "axis": "x", "onset_s": 10.0, "duration_s": 4.0, "amplitude_deg": 1.5}
    path = tiny_study(tmp_path, traces=[{"name": "late", "motion": [late]}])
    out = tmp_path / "out"
    summary = run_study(path, out_dir=out, workers=1, progress=False)
    assert (out / "tracking_late_ukf.png").stat().st_size > 0
    (movement,) = summary["traces"]["late"]["movements_s"]
    assert movement[1] == pytest.approx(12.0)  # moving up to the last sample
    # no still run after the movement: no convergence time
    assert all(math.isnan(r["convergence_s"]) for r in summary["rows"])
    with (out / "criteria.csv").open() as f:
        assert {r["convergence_s"] for r in csv.DictReader(f)} == {"nan"}
    spec = load_study(path)
    data = simulate_trace(spec, 0, np.random.default_rng(0))
    start, end, stop = plot_window(data)
    n = data.t_s.size
    assert end == stop == n and data.t_s[start] == pytest.approx(9.0, abs=0.021)


# --------------------------------------------------------------------------- command line


def test_study_command_line(tmp_path, capsys):
    from mrisim.cli import main

    out = tmp_path / "out"
    path = tiny_study(tmp_path)
    assert main(["study", str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert (out / "criteria.csv").is_file() and (out / "tradeoff.png").is_file()
    bad = tiny_study(tmp_path, duration_s=-1.0)
    assert main(["study", str(bad), "--out", str(tmp_path / "never"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "duration_s" in err[0]
    assert not (tmp_path / "never").exists()
    assert main(["study", str(path), "--workers", "0"]) == 2


def test_study_on_a_dask_cluster_gives_the_local_criteria(tmp_path):
    """``mrisim study --scheduler ADDRESS`` runs the jobs on the cluster, with the same results."""
    distributed = pytest.importorskip("dask.distributed")
    from mrisim.cli import main

    path = tiny_study(tmp_path, predict_every=2)
    local, remote = tmp_path / "local", tmp_path / "remote"
    run_study(path, out_dir=local, workers=1, progress=False)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        argv = ["study", str(path), "--out", str(remote), "--scheduler", cluster.scheduler_address]
        assert main([*argv, "--no-progress"]) == 0
    assert criteria_without_timing(remote / "criteria.csv") == criteria_without_timing(
        local / "criteria.csv"
    )
    timing = {"step_median_ms"}
    rows = [
        [{k: v for k, v in r.items() if k not in timing} for r in json.loads(p.read_text())["rows"]]
        for p in (local / "criteria.json", remote / "criteria.json")
    ]
    assert rows[0] == rows[1]
    data = json.loads((remote / "criteria.json").read_text())
    assert data["scheduler"] == cluster.scheduler_address and data["workers"] is None
    assert math.isfinite(data["rows"][0]["crit1_mae_mm"])
    assert "dask.distributed cluster" in (remote / "README_section.md").read_text()
