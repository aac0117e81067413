"""Property-based tests: whatever a user writes, mrisim either runs it or says in one line
what is wrong (exit 2); a misbehaving plug-in costs only itself (exit 1); an interrupted
sweep resumes to the table an uninterrupted one writes."""

import copy
import csv
import math
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from mrisim.cli import main
from mrisim.run import folder

TINY = {
    "name": "prop",
    "seed": 0,
    "image": {"n": 16, "fov_mm": 250.0},
    "acquisition": {"n_spokes": 12, "tr_ms": 5.0},
    "motion": [
        {"type": "nod", "axis": "z", "amplitude_deg": 3.0, "onset_s": 0.0, "duration_s": 0.05}
    ],
    "tracker": {"sigma_mm": 0.1},
    "estimators": ["oracle", "static"],
}

SETTINGS = settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.lists(st.integers(-3, 3), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)

VALID = st.fixed_dictionaries(
    {
        "seed": st.integers(0, 2**63 - 1),
        "n": st.sampled_from([8, 12, 16]),
        "fov_mm": st.floats(50.0, 400.0),
        "n_spokes": st.integers(1, 16),
        "tr_ms": st.floats(1.0, 20.0),
        "ordering": st.sampled_from(["sequential", "golden", "tiny_golden"]),
        "sigma_mm": st.floats(0.0, 1.0),
        "dropout": st.floats(0.0, 0.5),
        "amplitude_deg": st.floats(-20.0, 20.0),
        "estimators": st.lists(
            st.sampled_from(["oracle", "none", "static", "ukf", "kalman_cv"]),
            min_size=1,
            max_size=3,
            unique=True,
        ),
    }
)


def _scenario(v):
    data = copy.deepcopy(TINY)
    data["seed"] = v["seed"]
    data["image"] = {"n": v["n"], "fov_mm": v["fov_mm"]}
    data["acquisition"] = {
        "n_spokes": v["n_spokes"],
        "tr_ms": v["tr_ms"],
        "ordering": v["ordering"],
    }
    data["tracker"] = {"sigma_mm": v["sigma_mm"], "dropout_probability": v["dropout"]}
    data["motion"][0]["amplitude_deg"] = v["amplitude_deg"]
    data["estimators"] = v["estimators"]
    return data


def _leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, (*path, i))
    yield path


def _set(node, path, value):
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def _outcome(tmp_path, data, capsys):
    """Run the scenario; return (exit status, stderr lines) and check nothing else escaped."""
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data, allow_unicode=True))
    out = tmp_path / "out"
    if out.exists():
        import shutil

        shutil.rmtree(out)
    validate = main(["validate", str(path)])
    validate_err = capsys.readouterr().err.strip().splitlines()
    status = main(["run", str(path), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert validate == (2 if status == 2 else 0), (validate, status, err)
    if status == 2:
        assert len(err) == 1 and len(validate_err) == 1 and err[0].startswith("mrisim: error: ")
        assert not out.exists()
    return status, err


@SETTINGS
@given(v=VALID)
def test_a_valid_generated_scenario_runs(tmp_path, capsys, v):
    status, err = _outcome(tmp_path, _scenario(v), capsys)
    assert status == 0, err
    assert (tmp_path / "out" / "metrics.json").is_file()


@SETTINGS
@given(v=VALID, pick=st.integers(0, 10_000), junk=JUNK)
def test_a_mutated_scenario_runs_or_is_one_line_with_exit_2(tmp_path, capsys, v, pick, junk):
    data = _scenario(v)
    paths = [p for p in _leaves(data) if p]
    path = paths[pick % len(paths)]
    _set(data, path, junk)
    status, err = _outcome(tmp_path, data, capsys)
    assert status in (0, 2), err


PLUGIN = """
import numpy as np
from mrisim.geometry.pose import Pose


class Misbehaving:
    name = "misbehaving"

    def __init__(self, *, method: str = "predict", how: str = "raise", at: int = 0):
        self.method, self.how, self.at, self.calls = method, how, at, 0

    def _act(self, method, sample=None):
        if method != self.method:
            return None
        self.calls += 1
        if self.calls <= self.at:
            return None
        if self.how == "raise":
            raise ArithmeticError("bad step")
        if self.how == "write" and sample is not None:
            sample.y[0] = 0.0
        if self.how == "nan":
            return Pose(np.full((3, 3), np.nan), np.zeros(3))
        if self.how == "shift_nan":
            return Pose(np.eye(3), [0.0, np.nan, 0.0])
        if self.how == "reflect":
            return Pose(np.diag([1.0, -1.0, 1.0]), np.zeros(3))
        if self.how == "wrong_type":
            return "a pose"
        return None

    def reset(self, setup):
        self._act("reset")

    def update(self, sample):
        self._act("update", sample)

    def predict(self, t_s):
        out = self._act("predict")
        return Pose.identity() if out is None else out
"""


@SETTINGS
@given(
    method=st.sampled_from(["reset", "update", "predict"]),
    how=st.sampled_from(["raise", "write", "nan", "shift_nan", "reflect", "wrong_type"]),
    at=st.integers(0, 8),
)
@example(method="reset", how="raise", at=0)  # harmful: the one reset raises
@example(method="reset", how="raise", at=1)  # harmless: reset is called once
def test_a_misbehaving_plugin_costs_only_itself(tmp_path, capsys, monkeypatch, method, how, at):
    # The figures are drawn end to end for failing estimators in test_faults.py; here they are
    # only checked to leave the failed estimator out (drawing them was most of this test's time).
    figures = []

    def figure(name):
        def stub(path, *args, **kwargs):
            labels = set(args[1] if name == "comparison" else args[3])
            figures.append((name, labels))
            Path(path).write_bytes(b"")

        return stub

    monkeypatch.setattr(folder, "comparison_figure", figure("comparison"))
    monkeypatch.setattr(folder, "pose_figure", figure("poses"))
    (tmp_path / "misbehaving_plugin.py").write_text(PLUGIN)
    data = copy.deepcopy(TINY)
    data["estimators"] = [
        "oracle",
        {
            "kind": "misbehaving_plugin:Misbehaving",
            "params": {"method": method, "how": how, "at": at},
        },
        "static",
    ]
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / f"out-{method}-{how}-{at}"
    status = main(["run", str(path), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    harmful = (
        (how == "raise" and (method != "reset" or at == 0))  # reset is called once
        or (method == "update" and how == "write")
        or (method == "predict" and how in ("nan", "shift_nan", "reflect", "wrong_type"))
    )
    drawn = {"comparison": {"misbehaving", "static"}, "poses": {"oracle", "misbehaving", "static"}}
    if not harmful:  # what reset and update return is ignored; predict has no sample to write
        assert status == 0, err
        assert figures == list(drawn.items())
        return
    assert status == 1, err
    assert figures == [(name, labels - {"misbehaving"}) for name, labels in drawn.items()]
    # labelled by the class's name attribute; the message names the call that failed
    assert len(err) == 1 and "estimator 'misbehaving' failed" in err[0]
    assert f" in {method}: " in err[0], err[0]
    metrics = yaml.safe_load((out / "metrics.json").read_text())["estimators"]
    assert set(metrics["misbehaving"]) == {"error"}
    assert metrics["oracle"]["nrmse"] == 0.0 and math.isfinite(metrics["static"]["nrmse"])


@pytest.fixture(scope="module")
def clean_table(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    (root / "base.yaml").write_text(yaml.safe_dump(TINY))
    sweep = {"name": "p", "scenario": "base.yaml", "output": "t.csv", "grid": {"seed": [0, 1, 2]}}
    (root / "sweep.yaml").write_text(yaml.safe_dump(sweep))
    assert main(["sweep", str(root / "sweep.yaml"), "--workers", "1", "--no-progress"]) == 0
    return root, (root / "t.csv").read_bytes()


def _values(data):
    rows = list(csv.DictReader(data.decode().splitlines()))
    skip = {"step_median_ms", "step_p95_ms"}
    return sorted(tuple((k, v) for k, v in r.items() if k not in skip) for r in rows)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(cut=st.floats(0.0, 1.0))
def test_an_interrupted_sweep_resumes_to_the_clean_table(clean_table, cut):
    root, clean = clean_table
    (root / "t.csv").write_bytes(clean[: int(cut * len(clean))])  # killed mid-write
    assert main(["sweep", str(root / "sweep.yaml"), "--workers", "1", "--no-progress"]) == 0
    resumed = (root / "t.csv").read_bytes()
    assert _values(resumed) == _values(clean)
    assert resumed.endswith(b"\n") and resumed.count(b"\n") == clean.count(b"\n")
