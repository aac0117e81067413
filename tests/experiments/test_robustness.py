"""Robustness studies: the file, the points, a tiny run, its targets and its README section."""

import csv
import json

import numpy as np
import pytest
import yaml

from mrisim.cli import main
from mrisim.errors import MrisimInputError
from mrisim.experiments.robustness import load_robustness, run_robustness, study_points
from mrisim.experiments.robustness.run import recovery_time_s
from mrisim.experiments.robustness.spec import RecoverySpec


def _tiny(tmp_path, small_scenario, **over):
    base_dir = tmp_path / "base"
    base_dir.mkdir(exist_ok=True)
    small_scenario["image"]["n"] = 32
    small_scenario["acquisition"]["n_spokes"] = 40
    small_scenario["estimators"] = [
        "none",
        {"kind": "static", "name": "rigid", "params": {"fit": "rigid"}},
    ]
    (base_dir / "base.yaml").write_text(yaml.safe_dump(small_scenario))
    study = {
        "name": "tiny",
        "scenario": "base/base.yaml",
        "seeds": 2,
        "output": "out",
        "factors": [
            {"name": "dropouts", "key": "tracker.dropout_probability", "values": [0.0, 0.05]},
            {
                "name": "calibration",
                "key": "tracker.calibration_error.rot_deg",
                "values": [[0, 0, 0], [0.5, -0.5, 0.5]],
                "estimators": [{"kind": "static", "name": "affine"}],
            },
        ],
        "presets": ["paper_em"],
        "targets": [
            {
                "name": "d",
                "factor": "dropouts",
                "value": 0.05,
                "ratio": 1.5,
                "estimators": ["rigid"],
            }
        ],
        **over,
    }
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


def test_points_share_the_clean_run_and_vary_one_key(tmp_path, small_scenario):
    spec = load_robustness(_tiny(tmp_path, small_scenario))
    points, scenarios = study_points(spec)
    assert len(points) == 2 * 2 * 2 + 2  # factors x values x seeds, + the preset's seeds
    # The dropouts factor's clean run and the preset run differ; the calibration factor's
    # clean run has an extra estimator, so it is a run of its own.
    assert len(scenarios) == len({p.run_key for p in points}) == 10
    cal = [p for p in points if p.group == "calibration" and p.value != [0, 0, 0]]
    assert all(p.data["tracker"]["calibration_error"]["rot_deg"] == [0.5, -0.5, 0.5] for p in cal)
    assert {p.seed for p in points} == {0, 1}
    preset = [p for p in points if p.group == "preset"]
    assert all(p.data["tracker"] == {"preset": "paper_em"} for p in preset)


def test_a_tiny_study_writes_its_table_summary_figures_and_section(tmp_path, small_scenario):
    path = _tiny(
        tmp_path, small_scenario, recovery={"duration_s": 1.6, "burst_start_s": 0.5, "burst_s": 0.4}
    )
    summary = run_robustness(path, workers=1, progress=False)
    out = tmp_path / "out"
    rows = list(csv.DictReader((out / "table.csv").open()))
    assert {r["group"] for r in rows} == {"dropouts", "calibration", "preset"}
    assert len([r for r in rows if r["group"] == "calibration"]) == 2 * 2 * 3
    saved = json.loads((out / "summary.json").read_text())
    assert saved["targets"][0]["name"] == "d"
    means = saved["factors"]["dropouts"]["estimators"]["rigid"]["rot_err_mean_deg"]["mean"]
    by_hand = [
        np.mean(
            [
                float(r["rot_err_mean_deg"])
                for r in rows
                if r["group"] == "dropouts"
                and r["estimator"] == "rigid"
                and json.loads(r["value"]) == v
            ]
        )
        for v in (0.0, 0.05)
    ]
    assert np.allclose(means, by_hand, rtol=1e-5)
    ratio = summary["targets"][0]["estimators"]["rigid"]["rot_ratio"]
    assert np.isclose(ratio, by_hand[1] / by_hand[0], rtol=1e-5)
    for name in ("factor_dropouts.png", "factor_calibration.png", "presets.png", "recovery.png"):
        assert (out / name).stat().st_size > 1000
    section = (out / "robustness_section.md").read_text()
    assert "### Targets" in section and "| d |" in section and "paper_em" in section
    assert set(saved["recovery"]) == {"none", "rigid"}


@pytest.mark.parametrize(
    ("over", "needle"),
    [
        ({"seeds": 0}, "seeds"),
        ({"presets": ["nope"]}, "unknown tracker preset"),
        (
            {
                "targets": [
                    {"name": "t", "factor": "x", "value": 0, "ratio": 2, "estimators": ["a"]}
                ]
            },
            "is not a factor",
        ),
        (
            {"factors": [{"name": "a", "key": "tracker.sigma_mm", "values": ["big"]}]},
            "factors[0].values: [0]",
        ),
        ({"scenario": "missing.yaml"}, "not found"),
        ({"recovery": {"burst_start_s": 1.9}}, "burst"),
    ],
)
def test_bad_study_files_are_one_line(tmp_path, small_scenario, over, needle):
    path = _tiny(tmp_path, small_scenario, **over)
    with pytest.raises(MrisimInputError) as info:
        run_robustness(path, workers=1, progress=False)
    assert "\n" not in str(info.value) and needle in str(info.value)
    assert not (tmp_path / "out").exists()


def test_a_bad_factor_value_is_refused_before_anything_runs(tmp_path, small_scenario):
    path = _tiny(
        tmp_path,
        small_scenario,
        factors=[{"name": "d", "key": "tracker.dropout_probability", "values": [0.0, 1.5]}],
        targets=[],
    )
    with pytest.raises(MrisimInputError, match="dropout_probability=1.5, seed 0"):
        run_robustness(path, workers=1, progress=False)


def test_recovery_time_is_measured_from_the_bursts_end():
    spec = RecoverySpec(burst_start_s=0.6, burst_s=0.5, duration_s=2.0, smooth_ms=5.0)
    t = np.arange(0, 2.0, 0.005)
    err = np.full(t.size, 0.1)
    err[(t >= 0.6) & (t < 1.3)] = 1.0  # still wrong 0.2 s after the burst
    rec, before, after = recovery_time_s(t, err, spec, 0.005)
    assert np.isclose(rec, 0.2, atol=0.006) and np.isclose(before, 0.1) and np.isclose(after, 0.1)
    err[(t >= 1.3) & (t < 1.31)] = 0.25  # a spike within 1.5 x 0.1 + 0.02 of the level: fine
    err[t > 1.5] = 1.0  # never settles
    assert recovery_time_s(t, err, spec, 0.005)[0] == np.inf


def test_the_committed_study_file_is_valid():
    spec = load_robustness("scenarios/robustness/robustness.yaml")
    points, scenarios = study_points(spec)
    assert len(spec.seed_list) >= 10 and len(spec.presets) >= 3
    assert {f.name for f in spec.factors} >= {
        "correlated_noise",
        "outliers",
        "dropouts",
        "occlusions",
        "calibration_rotation",
        "latency",
        "latency_jitter",
    }
    assert len(scenarios) < len(points)


def test_the_cli_runs_a_study(tmp_path, small_scenario, capsys):
    path = _tiny(
        tmp_path,
        small_scenario,
        presets=[],
        targets=[],
        factors=[{"name": "d", "key": "tracker.dropout_probability", "values": [0.0]}],
        seeds=1,
    )
    assert main(["robustness", str(path), "--workers", "1", "--no-progress"]) == 0
    assert (tmp_path / "out" / "summary.json").is_file()
    assert main(["robustness", str(tmp_path / "nope.yaml")]) == 2
