"""A sweep's table by the one output rule: its record, its lock, one row per point."""

import csv
import fcntl
import math
import os

import pytest
import yaml

import mrisim.experiments.sweep.run as sweep_run
from mrisim.cli import main
from mrisim.experiments.sweep import grid_points, load_sweep, run_sweep
from mrisim.experiments.sweep.run import NOT_FINITE
from mrisim.output import FILES_RECORD, LOCK_SUFFIX


@pytest.fixture
def sweep_file(tmp_path, small_scenario):
    small_scenario["estimators"] = ["none", "static"]
    small_scenario["image"]["n"] = 16
    small_scenario["acquisition"]["n_spokes"] = 16
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(small_scenario))

    def write(grid, output="out/table.csv"):
        spec = {"name": "tiny", "scenario": "base.yaml", "output": output, "grid": grid}
        path = tmp_path / "sweep.yaml"
        path.write_text(yaml.safe_dump(spec))
        return path

    return write


def _rows(path):
    return list(csv.DictReader(path.open()))


def _sweep(path, *extra):
    return main(["sweep", str(path), "--no-progress", "--workers", "1", *extra])


def test_a_users_csv_with_the_sweeps_header_is_refused_not_pruned(sweep_file, tmp_path, capsys):
    path = sweep_file({"seed": [0]})
    out = tmp_path / "out"
    assert _sweep(path) == 0
    table = out / "table.csv"
    header = table.read_text().splitlines()[0]
    mine = tmp_path / "mine"
    mine.mkdir()
    hand = f"{header}\n0,static,my,own,hand,entered,row,,,,\n"
    (mine / "table.csv").write_text(hand)
    capsys.readouterr()
    assert _sweep(path, "--out", str(mine)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "exists and mrisim did not write it" in err
    assert (mine / "table.csv").read_text() == hand


def test_the_table_is_recorded_before_its_first_row(sweep_file, tmp_path, monkeypatch):
    path = sweep_file({"seed": [0, 1]})

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_run, "run_point", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(load_sweep(path), workers=1, progress=False)
    # the interrupted table is still mrisim's: the next run resumes it
    assert "table.csv" in (tmp_path / "out" / FILES_RECORD).read_text()
    monkeypatch.undo()
    assert run_sweep(load_sweep(path), workers=1, progress=False).n_run == 2


def test_a_table_over_an_input_or_with_another_ending_is_refused(sweep_file, tmp_path, capsys):
    path = sweep_file({"seed": [0]}, output="base.yaml")
    assert _sweep(path) == 2
    assert "does not end in .csv" in capsys.readouterr().err
    trace = tmp_path / "trace.csv"
    trace.write_text("t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n1,0,0,0,0,0,0\n")
    base = yaml.safe_load((tmp_path / "base.yaml").read_text())
    base["motion"] = [{"type": "replay", "file": "trace.csv"}]
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    path = sweep_file({"seed": [0]}, output="trace.csv")
    assert _sweep(path) == 2
    assert "is the input file" in capsys.readouterr().err
    assert trace.read_text().endswith("1,0,0,0,0,0,0\n")


def test_a_second_sweep_on_the_table_is_refused_before_running(sweep_file, tmp_path, capsys):
    path = sweep_file({"seed": [0]})
    (tmp_path / "out").mkdir()
    fd = os.open(tmp_path / "out" / f".table.csv{LOCK_SUFFIX}", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    try:
        assert _sweep(path) == 2
    finally:
        os.close(fd)
    assert "another mrisim process" in capsys.readouterr().err
    assert not (tmp_path / "out" / "table.csv").exists()


def test_rows_written_twice_are_one_point_on_resume(sweep_file):
    path = sweep_file({"seed": [0, 1]})
    table = run_sweep(load_sweep(path), workers=1, progress=False).path
    lines = table.read_text().splitlines()
    table.write_text("\n".join([lines[0], *lines[1:], *lines[1:]]) + "\n")  # two writers
    again = run_sweep(load_sweep(path), workers=1, progress=False)
    assert (again.n_run, again.n_skipped) == (0, 2)
    assert table.read_text().splitlines() == lines


def test_a_repeated_grid_value_is_one_point(sweep_file):
    assert grid_points({"a": [1, 1, 2], "b": ["x", "x"]}) == [
        {"a": 1, "b": "x"},
        {"a": 2, "b": "x"},
    ]
    path = sweep_file({"seed": [0, 0, 1]})
    first = run_sweep(load_sweep(path), workers=1, progress=False)
    assert (first.n_run, len(_rows(first.path))) == (2, 4)
    again = run_sweep(load_sweep(path), workers=1, progress=False)
    assert (again.n_run, again.n_skipped) == (0, 2)


def test_a_point_with_nan_metrics_is_done_with_its_reason(sweep_file, monkeypatch):
    real = sweep_run.run_point
    calls = []

    def nan_static(*args):
        calls.append(1)
        result = real(*args)
        result.metrics["static"] = dict.fromkeys(result.metrics["static"], math.nan)
        return result

    monkeypatch.setattr(sweep_run, "run_point", nan_static)
    path = sweep_file({"seed": [0]})
    outcome = run_sweep(load_sweep(path), workers=1, progress=False)
    assert outcome.failures == [] and len(outcome.not_finite) == 1
    rows = {r["estimator"]: r for r in _rows(outcome.path)}
    assert rows["static"]["error"].startswith(NOT_FINITE) and "nrmse nan" in rows["static"]["error"]
    assert rows["static"]["nrmse"] == "nan" and rows["none"]["error"] == ""
    again = run_sweep(load_sweep(path), workers=1, progress=False)
    assert (again.n_run, again.n_skipped, len(calls)) == (0, 1, 1)
    assert _sweep(path) == 0  # done, not failed


@pytest.mark.parametrize(
    "grid",
    [
        {"seed": {"range": [0, 1_000_000_000]}},
        {"seed": {"range": [0, 1000]}, "tracker.sigma_mm": {"linspace": [0.01, 1.0, 1000]}},
    ],
)
def test_a_grid_too_large_for_memory_is_refused_up_front(sweep_file, tmp_path, grid, capsys):
    assert _sweep(sweep_file(grid)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "at most 100000" in err
    assert not (tmp_path / "out").exists()
