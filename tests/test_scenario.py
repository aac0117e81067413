"""Scenario validation: every bad input is one line naming file and field."""

import pytest

from mrisim.errors import MrisimInputError
from mrisim.run.builder import check_scenario
from mrisim.scenario import load_scenario


def _error(write_yaml, data):
    path = write_yaml(data)
    with pytest.raises(MrisimInputError) as info:
        check_scenario(load_scenario(path))
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    return message


def test_small_scenario_is_valid(write_yaml, small_scenario):
    scenario = load_scenario(write_yaml(small_scenario))
    check_scenario(scenario)
    assert scenario.tracker.sigma_mm == 0.1
    assert [s.label for s in scenario.estimators] == ["oracle", "none", "static"]
    assert "n_spokes: 101" in scenario.resolved_yaml()


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (lambda d: d.update(colour="red"), "colour: unknown key"),
        (lambda d: d["acquisition"].update(n_spokes=0), "acquisition.n_spokes"),
        (lambda d: d["acquisition"].update(n_spokes="many"), "acquisition.n_spokes"),
        (lambda d: d["tracker"].update(sigma_mm=-0.1), "tracker.sigma_mm"),
        (lambda d: d["image"].update(n=63), "image.n"),
        (lambda d: d["motion"][0].update(duration_s=-1), "motion[0]"),
        (lambda d: d["motion"][0].update(type="wobble"), "motion[0]"),
        (lambda d: d["estimators"].append("kalmanish"), "estimators[3].kind"),
        (lambda d: d["estimators"].append("static"), "repeated: static"),
        (
            lambda d: d["estimators"].append({"kind": "static", "name": "s", "params": {"w": 1}}),
            "estimators[3]",
        ),
        (lambda d: d.update(phantom="no_such_phantom"), "no_such_phantom"),
        (lambda d: d.update(phantom="missing.yaml"), "missing.yaml"),
        (lambda d: d.update(motion=[{"type": "replay", "file": "nope.csv"}]), "nope.csv"),
        (lambda d: d.update(estimators=[]), "estimators"),
        (lambda d: d.update(base_dir="/"), "base_dir: unknown key"),
    ],
)
def test_bad_input_is_one_line_naming_the_field(write_yaml, small_scenario, change, expected):
    change(small_scenario)
    assert expected in _error(write_yaml, small_scenario)


def test_not_yaml_and_not_a_mapping(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(MrisimInputError, match="not valid YAML"):
        load_scenario(bad)
    bad.write_text("- just\n- a list\n")
    with pytest.raises(MrisimInputError, match="mapping"):
        load_scenario(bad)
    with pytest.raises(MrisimInputError, match="not found"):
        load_scenario(tmp_path / "absent.yaml")


def test_module_class_estimator_reference(write_yaml, small_scenario):
    small_scenario["estimators"].append(
        {"kind": "plugin_estimator:FirstSample", "params": {"scale": 2.0}}
    )
    scenario = load_scenario(write_yaml(small_scenario))
    check_scenario(scenario)
    assert scenario.estimators[-1].label == "first_sample"  # its class's name attribute
    small_scenario["estimators"][-1]["params"]["scale"] = -1.0
    assert "scale must be positive" in _error(write_yaml, small_scenario)


def test_every_shipped_scenario_and_sweep_validates():
    from pathlib import Path

    from mrisim.experiments.sweep import load_sweep

    root = Path(__file__).resolve().parents[1] / "scenarios"
    scenarios = sorted(root.glob("*.yaml"))
    assert any(p.name == "quickstart.yaml" for p in scenarios)
    for path in scenarios:
        check_scenario(load_scenario(path))
    for path in sorted((root / "sweeps").glob("*.yaml")):
        spec = load_sweep(path)
        assert (path.parent / spec.scenario).is_file()
    from mrisim.experiments.study import load_study

    studies = sorted(root.glob("studies*/*.yaml"))
    assert len(studies) >= 2
    for path in studies:
        load_study(path)
