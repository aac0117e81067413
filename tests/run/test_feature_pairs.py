"""validate = run where scenario features meet, and the runs that were silently wrong.

A pairwise covering array (allpairspy) over the features of a scenario:
every pair of values of any two features appears in at least one tiny
scenario. Whatever ``check_scenario`` (what ``mrisim validate`` runs)
accepts must run and write its folder; whatever it refuses must be one line
(``MrisimInputError``, exit 2 at the command line). The fast suite runs a few
cases; ``-m slow`` runs the whole array.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from allpairspy import AllPairs

from mrisim.cli import main
from mrisim.errors import MrisimInputError
from mrisim.estimators.contract import InvalidPoseError, check_pose
from mrisim.estimators.registry import BUILTINS
from mrisim.geometry.pose import Pose
from mrisim.run.builder import check_scenario, parse_scenario, run_scenario
from mrisim.run.folder import write_json, write_run

PLUGIN = """
from mrisim.geometry.pose import Pose


class Plain:
    name = "plain"

    def reset(self, setup):
        pass

    def update(self, sample):
        pass

    def predict(self, t_s):
        return Pose.identity()
"""

FEATURES = {
    "phantom": ["acr_slice1", "acr"],
    "physics": [None, "planar", "slice"],
    "coils": [None, {"model": "birdcage", "count": 4}],
    "noise": [None, {"snr": 30.0}, {"noise_sigma": 20.0}],
    "retrospective": [None, {"enabled": True}, {"enabled": True, "reacquire": {"max_spokes": 4}}],
    "exports": [(False, False), (True, False), (False, True), (True, True)],
    "tracker": [None, "optical_marker", "markerless_surface", "paper_em"],
    "kind": [*BUILTINS, "feature_plugin:Plain"],
    "label": [None, "custom", "a.b+c-d_1"],
}
CASES = [dict(zip(FEATURES, values, strict=True)) for values in AllPairs(list(FEATURES.values()))]
#: The fast suite's share of the array: cases spread over it (not the numba-compiled Hankel
#: estimators, whose first use compiles for tens of seconds).
FAST = [c for c in CASES if not c["kind"].startswith("hankel")][::12]


def scenario_of(case: dict) -> dict:
    acq: dict = {"n_spokes": 40, "tr_ms": 5.0}
    if case["physics"] is not None:
        acq["physics"] = case["physics"]
    if case["coils"] is not None:
        acq["coils"] = case["coils"]
    if case["noise"] is not None:
        acq.update(case["noise"])
    estimator: dict = {"kind": case["kind"]}
    if case["kind"] in ("hankel", "hankel_kalman"):
        estimator["params"] = {"window": 10}
    if case["label"] is not None:
        estimator["name"] = case["label"]
    data = {
        "name": "pair",
        "phantom": case["phantom"],
        "image": {"n": 32, "fov_mm": 250.0},
        "acquisition": acq,
        "motion": [
            {"type": "nod", "axis": "z", "amplitude_deg": 2.0, "onset_s": 0.05, "duration_s": 0.1}
        ],
        "estimators": [{"kind": "none", "name": "ref"}, estimator],
        "output": {"ismrmrd": case["exports"][0], "nifti": case["exports"][1]},
    }
    if case["tracker"] is not None:
        data["tracker"] = {"preset": case["tracker"]}
    if case["retrospective"] is not None:
        data["retrospective"] = case["retrospective"]
    return data


def check_case(case: dict, tmp_path: Path) -> str:
    """'refused' or 'ran'; fails on anything else."""
    (tmp_path / "feature_plugin.py").write_text(PLUGIN)
    try:
        scenario = parse_scenario(scenario_of(case), source="pair.yaml", base_dir=tmp_path)
        check_scenario(scenario)
    except MrisimInputError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("pair.yaml"), str(exc)
        return "refused"
    run = run_scenario(scenario)
    assert not run.failures, {k: f.message for k, f in run.failures.items()}
    write_run(run, tmp_path / "out")
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert set(metrics["estimators"]) == {"ref", scenario.estimators[1].label}
    return "ran"


def test_the_covering_array_covers_every_pair():
    names = list(FEATURES)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            seen = {(repr(c[a]), repr(c[b])) for c in CASES}
            assert len(seen) == len(FEATURES[a]) * len(FEATURES[b]), (a, b)


def test_validate_refuses_in_one_line_and_accepts_most_pairs(tmp_path):
    (tmp_path / "feature_plugin.py").write_text(PLUGIN)
    accepted = 0
    for case in CASES:
        try:
            scenario = parse_scenario(scenario_of(case), source="pair.yaml", base_dir=tmp_path)
            check_scenario(scenario)
            accepted += 1
        except MrisimInputError as exc:
            assert "\n" not in str(exc) and str(exc).startswith("pair.yaml"), str(exc)
    assert accepted >= len(CASES) // 2


@pytest.mark.parametrize("case", FAST, ids=lambda c: f"{c['phantom']}-{c['kind']}")
def test_validate_accepts_only_what_runs(case, tmp_path):
    check_case(case, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['phantom']}-{c['kind']}")
def test_validate_accepts_only_what_runs_whole_array(case, tmp_path):
    check_case(case, tmp_path)


# --------------------------------------------------------------------------- known cases


def tiny(**acquisition) -> dict:
    return {
        "name": "tiny",
        "phantom": "acr_slice1",
        "image": {"n": 32, "fov_mm": 250.0},
        "acquisition": {"n_spokes": 40, "tr_ms": 5.0, **acquisition},
        "estimators": ["none"],
    }


def refused(data: dict, base_dir: Path | None = None) -> str:
    with pytest.raises(MrisimInputError) as info:
        check_scenario(parse_scenario(data, source="t.yaml", base_dir=base_dir))
    message = str(info.value)
    assert "\n" not in message
    return message


def test_snr_with_the_3d_phantom_runs_and_is_defined_on_its_slice():
    data = tiny(snr=25.0)
    data["phantom"] = "acr"
    run = run_scenario(parse_scenario(data, source="t.yaml"))
    assert run.noise_sigma > 0 and math.isfinite(run.noise_sigma)


def test_a_zero_intensity_phantom_is_refused_up_front(tmp_path):
    import yaml

    from mrisim.phantom.files import phantom_path

    spec = yaml.safe_load(Path(phantom_path("acr_slice1")).read_text())
    text = yaml.safe_dump(spec)
    zeroed = yaml.safe_load(text)

    def zero(obj):
        if isinstance(obj, dict):
            return {k: (0.0 if k == "intensity" else zero(v)) for k, v in obj.items()}
        if isinstance(obj, list):
            return [zero(v) for v in obj]
        return obj

    (tmp_path / "dark.yaml").write_text(yaml.safe_dump(zero(zeroed)))
    data = tiny()
    data["phantom"] = str(tmp_path / "dark.yaml")
    assert "gives no signal" in refused(data)


def test_a_noise_sigma_of_1e300_is_refused():
    assert "acquisition.noise_sigma" in refused(tiny(noise_sigma=1e300))
    assert "acquisition.snr" in refused(tiny(snr=1e-300))


def test_a_hankel_window_longer_than_the_scan_is_refused():
    data = tiny()
    data["estimators"] = [{"kind": "hankel", "params": {"window": 60}}]
    assert "estimators[0].params.window: 60 needs 61 tracker samples" in refused(data)


def plugin_scenario(tmp_path: Path, source: str, kind: str) -> dict:
    (tmp_path / f"{kind.split(':')[0]}.py").write_text(source, encoding="utf-8")
    data = tiny()
    data["estimators"] = ["none", kind]
    return data


def test_a_plugin_with_a_syntax_error_is_exit_2(tmp_path, capsys):
    data = plugin_scenario(tmp_path, "class Broken(:\n    pass\n", "broken_mod:Broken")
    assert "syntax error in broken_mod.py line 1" in refused(data, tmp_path)
    import yaml

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["validate", str(path)]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_a_plugin_that_raises_while_importing_is_exit_2(tmp_path):
    data = plugin_scenario(tmp_path, "raise RuntimeError('no licence')\n", "raising_mod:X")
    assert "importing it raised RuntimeError: no licence" in refused(data, tmp_path)


def test_a_plugin_asking_for_the_truth_is_refused(tmp_path):
    source = PLUGIN.replace('name = "plain"', 'name = "plain"\n    needs_truth = True')
    data = plugin_scenario(tmp_path, source, "truthy_mod:Plain")
    assert "needs_truth = True, which only the built-in oracle may" in refused(data, tmp_path)


def test_a_non_ascii_plugin_is_refused_up_front(tmp_path):
    source = PLUGIN.replace("class Plain:", "class Ünïcode:")
    data = plugin_scenario(tmp_path, source, "uni_mod:Ünïcode")
    assert "is not ASCII" in refused(data, tmp_path)


def test_a_plugin_that_closes_stdout_still_gets_its_results_written(tmp_path, capfd):
    source = PLUGIN.replace(
        "    def reset(self, setup):\n        pass",
        "    def reset(self, setup):\n        import sys\n        sys.stdout.close()",
    )
    data = plugin_scenario(tmp_path, source, "closer_mod:Plain")
    import yaml

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    saved = sys.stdout
    sys.stdout = open(os.dup(1), "w")  # noqa: SIM115 - the plug-in closes it, not pytest's
    try:
        code = main(["run", str(path), "--out", str(out), "--no-progress"])
    finally:
        if not sys.stdout.closed:
            sys.stdout.close()
        sys.stdout = saved
    assert code == 0
    assert (out / "results.h5").is_file()
    assert "plain" in capfd.readouterr().out  # labelled by its name attribute


def test_a_pose_beyond_any_bore_is_refused_like_a_non_finite_one():
    far = Pose(np.eye(3), np.array([1e300, 0.0, 0.0]))
    with pytest.raises(InvalidPoseError, match="beyond 10000 mm"):
        check_pose(far, "far", 3)
    check_pose(Pose(np.eye(3), np.array([500.0, 0.0, 0.0])), "near", 3)


def test_non_finite_values_are_json_null_with_their_reason(tmp_path):
    path = tmp_path / "m.json"
    write_json(path, {"a": {"mean": float("inf"), "max": 1.0}, "b": [float("nan")]})
    text = path.read_text()
    assert "Infinity" not in text and "NaN" not in text
    data = json.loads(text)
    assert data["a"]["mean"] is None and data["b"] == [None]
    assert data["null_values"]["a.mean"].startswith("inf")
    assert data["null_values"]["b[0]"].startswith("nan")
