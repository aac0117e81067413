"""Sweeps: grid expansion, overrides, the table, resuming, bad grids."""

import csv

import pytest
import yaml

from mrisim.cli import main
from mrisim.errors import MrisimInputError
from mrisim.sweep import apply_override, grid_points, load_sweep, run_sweep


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
    out, n_run, n_skipped = run_sweep(spec, workers=2, progress=False)
    assert (n_run, n_skipped) == (4, 0)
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
    out, n_run, n_skipped = run_sweep(spec, workers=1, progress=False)
    assert (n_run, n_skipped) == (0, 4)
    assert len(list(csv.DictReader(out.open()))) == 8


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
    local_out, _, _ = run_sweep(spec, workers=2, progress=False)
    local = _table(local_out)
    local_out.unlink()
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        out, n_run, _ = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False)
    assert n_run == 4
    remote = _table(out)
    assert remote.keys() == local.keys()
    for key, row in remote.items():
        for col in ("nrmse", "ssim", "rot_err_mean_deg", "trans_err_max_mm"):
            # Equal up to BLAS rounding (SSIM's filters run on other threads).
            assert float(row[col]) == pytest.approx(float(local[key][col]), rel=1e-9)
