"""The one experiment runner: each kind on a dask.distributed cluster gives the local rows;
``--out DIR`` for every kind; the old spellings' one-line deprecation messages."""

from __future__ import annotations

import csv
import dataclasses
import math

import pytest
import yaml

from mrisim.cli import main
from mrisim.experiments.latency.run import LatencyExperiment
from mrisim.experiments.robustness.run import RobustnessExperiment
from mrisim.experiments.runner import run_experiment
from mrisim.experiments.study.run import StudyExperiment
from mrisim.experiments.study.spec import load_study
from mrisim.experiments.sweep import SweepExperiment

#: Columns that are wall-clock timings, not results.
TIMING = {"step_median_ms", "step_p95_ms", "update_ms", "predict_ms"}

NOD = {"type": "nod", "axis": "x", "onset_s": 1.5, "duration_s": 1.0, "amplitude_deg": 1.5}


def _base_scenario(tmp_path, small_scenario):
    small_scenario["image"]["n"] = 32
    small_scenario["acquisition"]["n_spokes"] = 40
    small_scenario["estimators"] = ["none", "static"]
    path = tmp_path / "base.yaml"
    path.write_text(yaml.safe_dump(small_scenario))
    return path


def _sweep(tmp_path, small_scenario):
    _base_scenario(tmp_path, small_scenario)
    spec = {"name": "tiny_sweep", "scenario": "base.yaml", "grid": {"seed": [0, 1]}}
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _study(tmp_path, small_scenario):
    spec = {
        "name": "tiny_study",
        "seed": 3,
        "duration_s": 6.0,
        "tracker": {"period_ms": 20.0, "sigma_mm": 0.1, "sigma_vectors": 0.01},
        "traces": [{"name": "nod", "motion": [NOD]}],
        "sweeps": [{"estimator": "ukf", "param": "nu", "values": [1e-6, 1e-2]}],
        "criteria": {"warmup_s": 1.0, "settle_s": 1.0, "min_still_s": 1.0},
    }
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _robustness(tmp_path, small_scenario):
    _base_scenario(tmp_path, small_scenario)
    spec = {
        "name": "tiny_robustness",
        "scenario": "base.yaml",
        "seeds": 1,
        "factors": [{"name": "d", "key": "tracker.dropout_probability", "values": [0.0, 0.1]}],
    }
    path = tmp_path / "robustness.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _latency(tmp_path, small_scenario):
    spec = {
        "name": "tiny_latency",
        "seed": 1,
        "duration_s": 3.0,
        "spoke_ms": 5.0,
        "latencies_spokes": [1, 4],
        "warmup_s": 1.0,
        "trackers": [{"name": "t", "tracker": {"period_ms": 5.0}}],
        "recordings": [{"name": "r1", "motion": [NOD]}, {"name": "r2", "motion": []}],
        "tune_on": "r1",
        "estimators": ["static", {"kind": "ukf", "tune": {"nu": [1e-6, 1e-4]}}],
    }
    path = tmp_path / "latency.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


KINDS = {
    "sweep": (SweepExperiment, _sweep),
    "study": (StudyExperiment, _study),
    "robustness": (RobustnessExperiment, _robustness),
    "latency": (LatencyExperiment, _latency),
}


def _table(experiment, folder):
    """The experiment's rows as its table file holds them, timing columns left out."""
    name = {"sweep": "sweep.csv", "study": "criteria.csv"}.get(experiment.kind, "table.csv")
    with (folder / name).open(newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def _typed_rows(experiment):
    """The rows the experiment built, without timings, comparable with ==."""
    out = []
    for row in experiment.rows():
        if isinstance(row, dict):
            data = row
        else:
            data = row.as_dict() if hasattr(row, "as_dict") else dataclasses.asdict(row)
        out.append(
            {k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in data.items()}
        )
    return [{k: v for k, v in r.items() if k not in TIMING} for r in out]


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_each_kind_on_a_dask_cluster_gives_the_local_rows(kind, tmp_path, small_scenario):
    """Through the runner and through ``mrisim KIND FILE --out DIR --scheduler ADDRESS``."""
    distributed = pytest.importorskip("dask.distributed")
    cls, make = KINDS[kind]
    path = make(tmp_path, small_scenario)
    local = cls.load(path)
    run_experiment(local, out=tmp_path / "local", workers=1, progress=False)
    remote = cls.load(path)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        run_experiment(
            remote, out=tmp_path / "remote", scheduler=cluster.scheduler_address, progress=False
        )
        command = [kind, str(path), "--out", str(tmp_path / "cli"), "--no-progress"]
        assert main([*command, "--scheduler", cluster.scheduler_address]) == 0
    assert _table(remote, tmp_path / "remote") == _table(local, tmp_path / "local")
    assert _table(local, tmp_path / "cli") == _table(local, tmp_path / "local")
    if kind != "sweep":  # a sweep's rows are appended as they come, not kept
        assert _typed_rows(remote) == _typed_rows(local)
    assert len(_table(local, tmp_path / "local")) > 0


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_out_dir_works_for_every_kind(kind, tmp_path, small_scenario, capsys):
    _, make = KINDS[kind]
    path = make(tmp_path, small_scenario)
    out = tmp_path / "chosen"
    assert main([kind, str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    written = {p.name for p in out.iterdir()}
    expected = {
        "sweep": "sweep.csv",
        "study": "criteria.csv",
        "robustness": "table.csv",
        "latency": "table.csv",
    }[kind]
    assert expected in written
    assert not (tmp_path / "results").exists()
    assert "deprecated" not in capsys.readouterr().err


def test_sweep_out_file_is_deprecated_but_works(tmp_path, small_scenario, capsys):
    path = _sweep(tmp_path, small_scenario)
    table = tmp_path / "old" / "mine.csv"
    assert main(["sweep", str(path), "--out", str(table), "--workers", "1", "--no-progress"]) == 0
    assert len(list(csv.DictReader(table.open()))) == 4  # 2 points x 2 estimators
    err = [line for line in capsys.readouterr().err.splitlines() if "deprecated" in line]
    assert len(err) == 1 and "--out" in err[0] and "mine.csv" in err[0]


def test_study_old_timing_spelling_is_one_line_each_and_the_same_spec(tmp_path, capsys):
    new = tmp_path / "new.yaml"
    old = tmp_path / "old.yaml"
    data = yaml.safe_load(_study(tmp_path, None).read_text())
    new.write_text(yaml.safe_dump({**data, "tracker": {**data["tracker"], "latency_ms": 40.0}}))
    tracker = {k: v for k, v in data["tracker"].items() if k != "period_ms"}
    old_data = {**data, "tracker": tracker, "sample_period_ms": 20.0, "latency_ms": 40.0}
    old.write_text(yaml.safe_dump(old_data))
    capsys.readouterr()
    a = load_study(new)
    assert "deprecated" not in capsys.readouterr().err
    b = load_study(old)
    err = capsys.readouterr().err.strip().splitlines()
    assert a.model_dump() == b.model_dump()
    assert repr(a.tracker_config()) == repr(b.tracker_config())
    assert (a.period_s, a.latency_s) == (b.period_s, b.latency_s) == (0.02, 0.04)
    assert err == [
        f"mrisim: deprecated: {old}: sample_period_ms -> tracker.period_ms "
        "(the old spelling goes in the next release)",
        f"mrisim: deprecated: {old}: latency_ms -> tracker.latency_ms "
        "(the old spelling goes in the next release)",
    ]


def test_latency_old_timing_spelling_is_deprecated_and_the_same_tracker(
    tmp_path, small_scenario, capsys
):
    from mrisim.experiments.latency.spec import load_latency

    new = _latency(tmp_path, small_scenario)
    data = yaml.safe_load(new.read_text())
    data["trackers"] = [{"name": "t", "period_ms": 5.0, "tracker": {"latency_ms": 0.0}}]
    old = tmp_path / "old.yaml"
    old.write_text(yaml.safe_dump(data))
    capsys.readouterr()
    a = load_latency(new)
    assert "deprecated" not in capsys.readouterr().err
    b = load_latency(old)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith(f"mrisim: deprecated: {old}: ") for line in err)
    assert "trackers[t].period_ms -> trackers[].tracker.period_ms" in err[0]
    assert "trackers[t].tracker.latency_ms: 0 -> leave it out" in err[1]
    assert a.model_dump() == b.model_dump()
    assert repr(a.trackers[0].config()) == repr(b.trackers[0].config())
    assert a.trackers[0].config().latency_s == 0.0 and a.trackers[0].period_ms == 5.0
