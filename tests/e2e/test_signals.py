"""Signals that leave nothing behind, sent to a real ``python -m mrisim.cli`` process.

Each test starts the command line in a subprocess on a tiny scenario, waits
until it is in the stage under test (a flag file the stage touches; polled,
not slept for), sends a real signal and checks the exit status, the one line,
that no temporary folder is left and that the earlier output is intact. Most
are marked slow (each starts Python and mrisim, a sweep also two workers:
several seconds of CPU); ``-m slow`` runs them.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest
import yaml

from mrisim.cli import main

REPO = Path(__file__).resolve().parents[2]

PLUGINS = textwrap.dedent(
    """
    import os
    import pathlib
    import threading
    import time

    from mrisim.geometry.pose import Pose


    class Slow:
        '''Touches $MRISIM_TEST_FLAG and sleeps at every sample: a run that takes its time.'''

        name = "slow"

        def reset(self, setup):
            pass

        def update(self, sample):
            pathlib.Path(os.environ["MRISIM_TEST_FLAG"]).touch()
            time.sleep(0.05)

        def predict(self, t_s):
            return Pose.identity()


    class Lingers:
        '''Leaves a non-daemon thread running for an hour.'''

        name = "lingers"

        def reset(self, setup):
            threading.Thread(target=time.sleep, args=(3600,), name="left-behind").start()

        def update(self, sample):
            pass

        def predict(self, t_s):
            return Pose.identity()
    """
)

#: Slows every HDF5 dataset write and touches the flag: the run is held in its HDF5 stage.
SLOW_HDF5 = textwrap.dedent(
    """
    import os, pathlib, runpy, time
    import h5py
    _create = h5py.Group.create_dataset
    def _slow(self, *args, **kwargs):
        pathlib.Path(os.environ["MRISIM_TEST_FLAG"]).touch()
        time.sleep(0.1)
        return _create(self, *args, **kwargs)
    h5py.Group.create_dataset = _slow
    runpy.run_module("mrisim.cli", run_name="__main__", alter_sys=True)
    """
)


@pytest.fixture
def work(tmp_path, small_scenario):
    (tmp_path / "signal_plugins.py").write_text(PLUGINS)
    small_scenario["image"]["n"] = 16
    small_scenario["acquisition"]["n_spokes"] = 16
    small_scenario["estimators"] = ["none", "static"]

    def scenario(*plugins, n_spokes=16, name="scenario.yaml"):
        data = {**small_scenario, "acquisition": {**small_scenario["acquisition"]}}
        data["acquisition"]["n_spokes"] = n_spokes
        data["estimators"] = ["none", "static"] + [
            {"kind": f"signal_plugins:{p}", "name": p.lower()} for p in plugins
        ]
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        return path

    return scenario


def _start(cwd: Path, *argv: str, prelude: str | None = None) -> subprocess.Popen:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
        "MRISIM_TEST_FLAG": str(cwd / "stage.flag"),
    }
    head = ["-c", prelude] if prelude else ["-m", "mrisim.cli"]
    return subprocess.Popen(
        [sys.executable, *head, *argv],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # the test's own process group gets no signal
    )


def _wait_for(condition, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    end = time.monotonic() + timeout_s
    while not condition():
        if proc.poll() is not None:
            pytest.fail(f"ended ({proc.returncode}) before the stage: {proc.stderr.read()}")
        if time.monotonic() > end:
            proc.kill()
            pytest.fail("the stage was not reached")
        time.sleep(0.02)


def _finish(proc: subprocess.Popen, timeout_s: float = 60.0) -> tuple[int, list[str]]:
    try:
        _, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        pytest.fail(f"still running {timeout_s} s after the signal: {err}")
    return proc.returncode, err.strip().splitlines()


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".partial-" in p.name or ".old-" in p.name)


def _earlier_output(scenario: Path, out: Path) -> str:
    assert main(["run", str(scenario), "--out", str(out), "--no-progress"]) == 0
    return (out / "metrics.json").read_text()


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_simulating_is_one_line_and_leaves_the_earlier_output(
    work, tmp_path, sig, status
):
    out = tmp_path / "res"
    before = _earlier_output(work(), out)
    proc = _start(tmp_path, "run", str(work("Slow", n_spokes=400)), "--out", "res", "--no-progress")
    _wait_for((tmp_path / "stage.flag").exists, proc)
    proc.send_signal(sig)
    code, err = _finish(proc)
    assert code == status
    assert err == [
        f"mrisim: interrupted{'' if sig == signal.SIGINT else ' (SIGTERM)'}; "
        "nothing half-written was left"
    ]
    assert (out / "metrics.json").read_text() == before and _leftovers(tmp_path) == []


@pytest.mark.parametrize(
    ("sig", "status"),
    [pytest.param(signal.SIGINT, 130, marks=pytest.mark.slow), (signal.SIGTERM, 143)],
)
def test_a_signal_during_the_hdf5_write_is_not_swallowed(work, tmp_path, sig, status):
    out = tmp_path / "res"
    scenario = work()
    before = _earlier_output(scenario, out)
    proc = _start(
        tmp_path, "run", str(scenario), "--out", "res", "--no-progress", prelude=SLOW_HDF5
    )
    _wait_for((tmp_path / "stage.flag").exists, proc)
    assert len(_leftovers(tmp_path)) == 1  # the temporary folder is being written
    proc.send_signal(sig)
    code, err = _finish(proc)
    assert code == status and len(err) == 1 and err[0].startswith("mrisim: interrupted")
    assert (out / "metrics.json").read_text() == before and _leftovers(tmp_path) == []


@pytest.mark.slow
def test_a_killed_runs_partial_folder_is_removed_by_the_next_run(work, tmp_path):
    scenario = work()
    proc = _start(
        tmp_path, "run", str(scenario), "--out", "res", "--no-progress", prelude=SLOW_HDF5
    )
    _wait_for((tmp_path / "stage.flag").exists, proc)
    proc.send_signal(signal.SIGKILL)
    code, _ = _finish(proc)
    assert code == -signal.SIGKILL
    assert len(_leftovers(tmp_path)) == 1 and not (tmp_path / "res").exists()
    _earlier_output(scenario, tmp_path / "res")
    assert _leftovers(tmp_path) == []


def _sweep_file(tmp_path: Path, scenario: Path) -> Path:
    spec = {
        "name": "sig",
        "scenario": scenario.name,
        "output": "sw/table.csv",
        "grid": {"seed": [0, 1, 2, 3]},
    }
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGKILL, -9)])
def test_a_sweeps_workers_end_with_their_parent(work, tmp_path, sig, status):
    sweep = _sweep_file(tmp_path, work("Slow", n_spokes=400))
    proc = _start(tmp_path, "sweep", str(sweep), "--workers", "2", "--no-progress")
    parent = psutil.Process(proc.pid)
    _wait_for((tmp_path / "stage.flag").exists, proc)  # a worker is inside a point
    children = parent.children(recursive=True)
    assert len(children) >= 2  # the two workers (and multiprocessing's resource tracker)
    proc.send_signal(sig)
    code, err = _finish(proc)
    assert code == status
    if sig != signal.SIGKILL:  # one line (no warning of leaked semaphores either)
        assert err == ["mrisim: interrupted (SIGTERM); nothing half-written was left"]
    _, alive = psutil.wait_procs(children, timeout=15)
    assert alive == [], f"left running: {[p.pid for p in alive]}"
    table = tmp_path / "sw" / "table.csv"
    assert not table.exists() or all(
        line.count(",") > 5 for line in table.read_text().split("\n")[:-1]
    )


def test_a_plugins_leftover_thread_does_not_keep_the_process_alive(work, tmp_path):
    proc = _start(tmp_path, "run", str(work("Lingers")), "--out", "res", "--no-progress")
    code, err = _finish(proc, timeout_s=60)
    assert code == 0, err
    metrics = json.loads((tmp_path / "res" / "metrics.json").read_text())
    assert "lingers" in json.dumps(metrics)
