"""Sweeps: grid expansion, overrides, the table, resuming, bad grids."""

import csv

import pytest
import yaml

from mrisim.cli import main
from mrisim.errors import MrisimInputError
from mrisim.experiments.sweep import apply_override, grid_points, load_sweep, run_sweep


def test_grid_points_and_override_by_hand():
    points = grid_points({"a": [1, 2], "b.c": ["x", "y", "z"]})
    assert len(points) == 6 and points[1] == {"a": 1, "b.c": "y"}
    data = {"tracker": {}, "estimators": ["none", {"kind": "static", "name": "s"}]}
    apply_override(data, "tracker.sigma_mm", 0.3)
    apply_override(data, "estimators.s.params.foo", 2)
    apply_override(data, "estimators.none.params.bar", 1)
    assert data["tracker"] == {"sigma_mm": 0.3}
    assert data["estimators"][1]["params"] == {"foo": 2}
    assert data["estimators"][0] == {"kind": "none", "params": {"bar": 1}}
    with pytest.raises(KeyError, match="no estimator labelled 'ukf'"):
        apply_override(data, "estimators.ukf.params.nu", 1.0)


@pytest.fixture
def sweep_file(tmp_path, small_scenario):
    small_scenario["estimators"] = ["none", "static"]
    small_scenario["image"]["n"] = 32
    small_scenario["acquisition"]["n_spokes"] = 51
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(small_scenario))
    spec = {
        "name": "tiny",
        "scenario": "base.yaml",
        "output": "out/table.csv",
        "grid": {"seed": {"range": [0, 2]}, "tracker.sigma_mm": [0.05, 0.2]},
    }
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def test_sweep_runs_every_point_once_and_resumes(sweep_file):
    spec = load_sweep(sweep_file)
    outcome = run_sweep(spec, workers=2, progress=False)
    out, n_run, n_skipped = outcome.path, outcome.n_run, outcome.n_skipped
    assert (n_run, n_skipped) == (4, 0) and outcome.failures == []
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 8  # 4 points x 2 estimators
    assert {(r["seed"], r["tracker.sigma_mm"]) for r in rows} == {
        ("0", "0.05"),
        ("0", "0.2"),
        ("1", "0.05"),
        ("1", "0.2"),
    }
    static = {
        r["tracker.sigma_mm"]: float(r["trans_err_mean_mm"])
        for r in rows
        if r["estimator"] == "static" and r["seed"] == "0"
    }
    assert static["0.2"] > 2 * static["0.05"]  # noise level reaches the pose error
    outcome = run_sweep(spec, workers=1, progress=False)
    assert (outcome.n_run, outcome.n_skipped) == (0, 4)
    assert len(list(csv.DictReader(out.open()))) == 8
    assert b"\r" not in out.read_bytes()  # plain \n line endings


def test_bad_grid_fails_before_running(sweep_file, tmp_path):
    spec = yaml.safe_load(sweep_file.read_text())
    spec["grid"]["tracker.sigma_mm"] = [0.1, -1.0]
    sweep_file.write_text(yaml.safe_dump(spec))
    with pytest.raises(MrisimInputError, match="tracker.sigma_mm"):
        run_sweep(load_sweep(sweep_file), workers=1, progress=False)
    assert not (tmp_path / "out").exists()
    assert main(["sweep", str(sweep_file), "--no-progress"]) == 2
    spec["grid"] = {"estimators.ukf.params.nu": [1.0]}
    sweep_file.write_text(yaml.safe_dump(spec))
    assert main(["sweep", str(sweep_file), "--no-progress"]) == 2


def _table(path):
    rows = list(csv.DictReader(path.open()))
    return {(r["seed"], r["tracker.sigma_mm"], r["estimator"]): r for r in rows}


def test_sweep_on_a_dask_cluster_gives_the_same_table(sweep_file):
    distributed = pytest.importorskip("dask.distributed")
    spec = load_sweep(sweep_file)
    local_out = run_sweep(spec, workers=2, progress=False).path
    local = _table(local_out)
    local_out.unlink()
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        outcome = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False)
    out = outcome.path
    assert outcome.n_run == 4
    remote = _table(out)
    assert remote.keys() == local.keys()
    for key, row in remote.items():
        for col in ("nrmse", "ssim", "rot_err_mean_deg", "trans_err_max_mm"):
            # Equal up to BLAS rounding (SSIM's filters run on other threads).
            assert float(row[col]) == pytest.approx(float(local[key][col]), rel=1e-9)


def _rows(path):
    return list(csv.DictReader(path.open()))


def test_a_changed_base_scenario_reruns_its_points(sweep_file, tmp_path):
    spec = load_sweep(sweep_file)
    first = run_sweep(spec, workers=1, progress=False)
    before = {(r["seed"], r["tracker.sigma_mm"], r["estimator"]): r for r in _rows(first.path)}
    base = yaml.safe_load((tmp_path / "base.yaml").read_text())
    base["motion"][0]["amplitude_deg"] = 2.0
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    again = run_sweep(spec, workers=1, progress=False)
    assert (again.n_run, again.n_skipped) == (4, 0)
    rows = _rows(again.path)
    assert len(rows) == 8  # the stale rows were replaced, not kept beside the new ones
    after = {(r["seed"], r["tracker.sigma_mm"], r["estimator"]): r for r in rows}
    assert after.keys() == before.keys()
    key = ("0", "0.05", "none")
    assert after[key]["point_hash"] != before[key]["point_hash"]
    assert float(after[key]["rot_err_max_deg"]) < float(before[key]["rot_err_max_deg"])


def test_a_torn_or_malformed_row_is_dropped_and_its_point_rerun(sweep_file):
    spec = load_sweep(sweep_file)
    path = run_sweep(spec, workers=1, progress=False).path
    lines = path.read_text().split("\n")
    assert lines[-1] == ""
    header, rows = lines[0], lines[1:-1]
    torn = rows[-1][: len(rows[-1]) // 2]  # an interrupted write: no newline
    garbled = rows[0].replace(rows[0].split(",")[3], "not-a-number", 1)
    path.write_text("\n".join([header, garbled, *rows[1:-1], torn]))
    again = run_sweep(spec, workers=1, progress=False)
    assert again.n_run == 2 and again.n_skipped == 2  # the two points they belonged to
    new_rows = _rows(path)
    assert len(new_rows) == 8
    assert all(r["nrmse"] and not r["error"] for r in new_rows)
    assert path.read_text().endswith("\n")


def test_a_failing_point_is_recorded_and_the_others_finish(sweep_file, tmp_path):
    (tmp_path / "flaky.py").write_text(
        "from mrisim.geometry.pose import Pose\n"
        "class Flaky:\n"
        "    name = 'flaky'\n"
        "    def __init__(self, *, fail_at_s: float = 1e9):\n"
        "        self.fail_at_s = fail_at_s\n"
        "    def reset(self, setup):\n"
        "        pass\n"
        "    def update(self, sample):\n"
        "        if sample.t_s > self.fail_at_s:\n"
        "            raise ZeroDivisionError('boom')\n"
        "    def predict(self, t_s):\n"
        "        return Pose.identity()\n"
    )
    base = yaml.safe_load((tmp_path / "base.yaml").read_text())
    base["estimators"].append({"kind": "flaky:Flaky", "name": "flaky"})
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    spec = yaml.safe_load(sweep_file.read_text())
    spec["grid"] = {"estimators.flaky.params.fail_at_s": [1e9, 0.1]}
    sweep_file.write_text(yaml.safe_dump(spec))
    outcome = run_sweep(load_sweep(sweep_file), workers=1, progress=False)
    assert outcome.n_run == 2 and len(outcome.failures) == 1
    assert "estimator 'flaky' failed at spoke" in outcome.failures[0]
    assert "ZeroDivisionError: boom" in outcome.failures[0]
    rows = _rows(outcome.path)
    failed = [r for r in rows if r["error"]]
    assert len(failed) == 1 and failed[0]["estimator"] == "flaky" and failed[0]["nrmse"] == ""
    ok = [r for r in rows if not r["error"]]
    assert len(ok) == 5 and all(float(r["nrmse"]) >= 0 for r in ok)
    # the failed point is run again next time; the good one is not
    again = run_sweep(load_sweep(sweep_file), workers=1, progress=False)
    assert (again.n_run, again.n_skipped) == (1, 1)
    assert main(["sweep", str(sweep_file), "--no-progress"]) == 1


def test_out_chooses_the_table_and_a_foreign_file_is_left_alone(sweep_file, tmp_path, capsys):
    mine = tmp_path / "mine.csv"
    mine.write_text("a,b\n1,2\n")
    assert main(["sweep", str(sweep_file), "--out", str(mine), "--no-progress"]) == 2
    assert "exists and mrisim did not write it" in capsys.readouterr().err
    assert mine.read_text() == "a,b\n1,2\n"
    chosen = tmp_path / "elsewhere" / "t.csv"
    assert main(["sweep", str(sweep_file), "--out", str(chosen), "--no-progress"]) == 0
    assert len(_rows(chosen)) == 8 and not (tmp_path / "out").exists()
