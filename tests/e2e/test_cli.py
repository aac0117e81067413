"""The CLI end to end on a small scenario."""

import json

import h5py
import numpy as np
import pytest

from mrisim.cli import main


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    import copy

    import yaml
    from conftest import SMALL

    root = tmp_path_factory.mktemp("run")
    path = root / "small.yaml"
    path.write_text(yaml.safe_dump(copy.deepcopy(SMALL)))
    out = root / "out"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    return path, out


def test_run_writes_results(small_run):
    _, out = small_run
    assert {p.name for p in out.iterdir()} == {
        ".mrisim-output.json",
        "results.h5",
        "metrics.json",
        "comparison.png",
        "comparison.pdf",
        "poses.png",
    }
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenario"] == "small" and metrics["seed"] == 3
    assert set(metrics["estimators"]) == {"oracle", "none", "static"}
    entry = metrics["estimators"]["static"]
    assert set(entry) == {"nrmse", "ssim", "rot_err_deg", "trans_err_mm", "step_ms"}
    assert set(entry["rot_err_deg"]) == {"mean", "max"}
    assert set(entry["step_ms"]) == {"median", "p95"}
    with h5py.File(out / "results.h5") as f:
        assert f.attrs["scenario_name"] == "small"
        assert "n_spokes: 101" in f.attrs["scenario_yaml"]
        assert f["estimators/static/kspace"].shape == f["trajectory/kx"].shape
        assert f["tracker/y"].shape[1] == f["tracker/observation_matrix"].shape[0]


def test_oracle_reproduces_gold_and_none_is_far_worse_than_static(small_run):
    _, out = small_run
    m = json.loads((out / "metrics.json").read_text())["estimators"]
    assert m["oracle"]["nrmse"] <= 1e-6
    assert m["oracle"]["rot_err_deg"]["max"] <= 1e-6
    assert m["none"]["nrmse"] > 3 * m["static"]["nrmse"]
    assert m["none"]["rot_err_deg"]["max"] > 5.5  # the 6-degree shake went uncorrected


def test_still_scenario_none_reproduces_gold(tmp_path, small_scenario, write_yaml):
    small_scenario["motion"] = []
    small_scenario["estimators"] = ["none"]
    out = tmp_path / "still"
    assert main(["run", str(write_yaml(small_scenario)), "--out", str(out), "--no-progress"]) == 0
    m = json.loads((out / "metrics.json").read_text())["estimators"]
    assert m["none"]["nrmse"] <= 1e-6


def test_same_seed_same_numbers(tmp_path, small_run):
    path, out = small_run
    again = tmp_path / "again"
    assert main(["run", str(path), "--out", str(again), "--no-progress"]) == 0
    with h5py.File(out / "results.h5") as a, h5py.File(again / "results.h5") as b:
        assert np.array_equal(a["tracker/y"][()], b["tracker/y"][()], equal_nan=True)
        assert np.array_equal(a["estimators/static/image"][()], b["estimators/static/image"][()])
    first = json.loads((out / "metrics.json").read_text())["estimators"]["static"]
    second = json.loads((again / "metrics.json").read_text())["estimators"]["static"]
    assert first["nrmse"] == second["nrmse"]


def test_bad_scenario_exits_2_with_one_line_and_no_output(
    tmp_path, small_scenario, write_yaml, capsys
):
    small_scenario["tracker"]["sigma_mm"] = -1.0
    out = tmp_path / "never"
    assert main(["run", str(write_yaml(small_scenario)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "tracker.sigma_mm" in err
    assert not out.exists()
    assert not list(tmp_path.glob(".never*"))


def test_failure_mid_run_leaves_no_partial_directory(
    tmp_path, small_scenario, write_yaml, monkeypatch, capsys
):
    small_scenario["estimators"] = ["static", {"kind": "plugin_estimator:FirstSample"}]
    path = write_yaml(small_scenario)
    out = tmp_path / "res"
    import mrisim.run.folder

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(mrisim.run.folder, "pose_figure", broken)
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 1
    assert "RuntimeError: disk full (run with --debug" in capsys.readouterr().err
    with pytest.raises(RuntimeError, match="disk full"):
        main(["run", str(path), "--out", str(out), "--no-progress", "--debug"])
    assert not out.exists()
    assert not list(tmp_path.glob(".res*"))


def test_validate_and_list(small_scenario, write_yaml, capsys):
    assert main(["validate", str(write_yaml(small_scenario))]) == 0
    assert main(["list"]) == 0
    text = capsys.readouterr().out
    assert "static" in text and "acr_slice1" in text
    assert "tracker presets" in text and "paper_em" in text and "optical_marker" in text
    small_scenario["estimators"] = ["nonexistent"]
    assert main(["validate", str(write_yaml(small_scenario))]) == 2


def test_warmup_compiles_the_kernels(capsys):
    assert main(["warmup"]) == 0
    assert "numba kernels" in capsys.readouterr().out
