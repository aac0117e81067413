"""One failing estimator costs only itself; interrupts and unexpected errors are one line."""

import json
import re
import subprocess
import sys
import textwrap

import pytest

from mrisim.cli import main

PLUGINS = textwrap.dedent(
    """
    import numpy as np
    from mrisim.geometry.pose import Pose


    class _Base:
        name = "base"

        def __init__(self, *, at_s: float = 0.05):
            self.at_s = at_s

        def reset(self, setup):
            self.t = 0.0

        def update(self, sample):
            self.t = sample.t_s

        def predict(self, t_s):
            return Pose.identity()


    class Raises(_Base):
        def update(self, sample):
            if sample.t_s >= self.at_s:
                raise ValueError("negative variance")


    class WrongType(_Base):
        def predict(self, t_s):
            return (np.eye(3), np.zeros(3))


    class NanShift(_Base):
        def predict(self, t_s):
            return Pose(np.eye(3), [np.nan, 0.0, 0.0]) if t_s >= self.at_s else Pose.identity()


    class BrokenInit(_Base):
        def __init__(self, *, at_s: float = 0.05):
            raise RuntimeError("licence server unreachable")


    class BrokenReset(_Base):
        def reset(self, setup):
            raise RuntimeError("clock not set")


    class BrokenSmooth(_Base):
        def smooth(self, setup, samples, times_s):
            raise FloatingPointError("singular window")


    class Interrupts(_Base):
        def update(self, sample):
            if sample.t_s >= self.at_s:
                raise KeyboardInterrupt
    """
)


@pytest.fixture
def scenario(tmp_path, small_scenario, write_yaml):
    (tmp_path / "faulty_plugins.py").write_text(PLUGINS)
    small_scenario["image"]["n"] = 32
    small_scenario["acquisition"]["n_spokes"] = 41

    def make(*kinds):
        small_scenario["estimators"] = ["oracle", "static"] + [
            {"kind": f"faulty_plugins:{k}", "name": k.lower()} for k in kinds
        ]
        return write_yaml(small_scenario)

    return make


def _run(path, out):
    return main(["run", str(path), "--out", str(out), "--no-progress"])


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("Raises", "'raises' failed at spoke 11 in update: ValueError: negative variance"),
        ("WrongType", "estimator 'wrongtype' failed at spoke 0 in predict: InvalidPoseError: "),
        ("NanShift", "at spoke 10 in predict: InvalidPoseError: .*the translation is not finite"),
        ("BrokenReset", "estimator 'brokenreset' failed in reset: RuntimeError: clock not set"),
        ("BrokenInit", "estimator 'brokeninit' failed in construction: RuntimeError: licence"),
    ],
)
def test_a_failing_estimator_costs_only_itself(scenario, tmp_path, capsys, kind, message):
    out = tmp_path / "res"
    assert _run(scenario(kind), out) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert re.search(message, err[0]), err[0]
    metrics = json.loads((out / "metrics.json").read_text())["estimators"]
    assert list(metrics) == ["oracle", "static", kind.lower()]
    assert set(metrics[kind.lower()]) == {"error"}
    assert metrics["oracle"]["nrmse"] == 0.0 and metrics["static"]["nrmse"] > 0
    assert (out / "comparison.png").is_file() and (out / "results.h5").is_file()


def test_a_failing_smooth_is_named_as_the_smooth_stage(scenario, small_scenario, tmp_path, capsys):
    small_scenario["retrospective"] = {"enabled": True}
    out = tmp_path / "res"
    assert _run(scenario("BrokenSmooth"), out) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "mrisim: estimator 'brokensmooth' failed in smooth: FloatingPointError: singular window"
    ]


def test_the_invalid_pose_message_blames_the_rotation_when_it_is_the_rotation():
    import numpy as np

    from mrisim.estimators.contract import InvalidPoseError, check_pose
    from mrisim.geometry.pose import Pose

    with pytest.raises(InvalidPoseError, match="rotation is not in SO\\(3\\)"):
        check_pose(Pose(np.diag([1.0, 1.0, -1.0]), np.zeros(3)), "x", 3)
    # the number that failed, to the digit that fails (det 1.001 used to print as "det 1")
    with pytest.raises(InvalidPoseError, match=r"\(det 1\.0010, \|R\^T R - I\| 2\.0e-03\)$"):
        check_pose(Pose(np.diag([1.0, 1.0, 1.001]), np.zeros(3)), "x", 3)
    with pytest.raises(InvalidPoseError, match=r"\(det 1\.00002, "):
        check_pose(Pose(np.diag([1.0, 1.0, 1.00002]), np.zeros(3)), "x", 3)
    with pytest.raises(InvalidPoseError, match=r"\(not finite\)$"):
        check_pose(Pose(np.full((3, 3), np.nan), np.zeros(3)), "x", 3)
    with pytest.raises(InvalidPoseError, match="translation is not finite"):
        check_pose(Pose(np.eye(3), [0.0, np.inf, 0.0]), "x", 3)


def test_ctrl_c_is_one_line_exit_130_and_nothing_written(scenario, tmp_path, capsys):
    out = tmp_path / "res"
    assert _run(scenario("Interrupts"), out) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["mrisim: interrupted; nothing half-written was left"]
    assert not out.exists() and not list(tmp_path.glob(".res*"))


def test_a_plugin_beside_the_scenario_needs_no_pythonpath(scenario, tmp_path):
    path = scenario("Raises")
    code = f"import sys; from mrisim.cli import main;sys.exit(main(['validate', {str(path)!r}]))"
    done = subprocess.run(
        [sys.executable, "-c", code], cwd="/", capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
