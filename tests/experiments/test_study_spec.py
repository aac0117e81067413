"""Tests for mrisim.experiments.study.spec: study files, their variants and their errors."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from study_helpers import tiny_study

from mrisim.errors import MrisimInputError
from mrisim.estimators import EstimatorSpec
from mrisim.experiments.study import load_study, parse_study, run_study, study_variants


def test_study_file_values_expand_and_variants_are_ordered(tmp_path):
    path = tiny_study(
        tmp_path,
        sweeps=[
            {"estimator": "ukf", "param": "nu", "values": {"logspace": [-4, -2, 3]}},
            {
                "estimator": "kalman_cv",
                "name": "kcv",
                "param": "accel_psd_translation_mm2_s3",
                "values": [1e-3],
                "params": {"accel_psd_rotation_rad2_s3": 1e-4},
            },
        ],
        tracking_plots={"ukf": [1e-3]},
    )
    spec = load_study(path)
    assert spec.sweeps[0].values == [1e-4, 1e-3, 1e-2]
    variants = study_variants(spec)
    assert [(v.label, v.value_text) for v in variants] == [
        ("static", ""),
        ("ukf", "1e-4"),
        ("ukf", "1e-3"),
        ("ukf", "1e-2"),
        ("kcv", "1e-3"),
    ]
    assert [v.key for v in variants] == [
        ("static", None),
        ("ukf", 1e-4),
        ("ukf", 1e-3),
        ("ukf", 1e-2),
        ("kcv", 1e-3),
    ]
    # the swept value set on the estimator's resolved parameters, the rest at their defaults
    assert variants[2].estimator.params["nu"] == 1e-3
    assert variants[2].estimator == EstimatorSpec.model_validate(
        {"kind": "ukf", "params": {"nu": 1e-3}}
    )
    assert variants[4].estimator == EstimatorSpec.model_validate(
        {
            "kind": "kalman_cv",
            "name": "kcv",
            "params": {
                "accel_psd_rotation_rad2_s3": 1e-4,
                "accel_psd_translation_mm2_s3": 1e-3,
            },
        }
    )
    assert spec.latency_s == pytest.approx(0.02)


def test_a_sweep_may_give_its_estimator_as_a_mapping_or_with_kind(tmp_path):
    flat = {
        "estimator": "kalman_cv",
        "name": "kcv",
        "params": {"accel_psd_rotation_rad2_s3": 1e-4},
        "param": "accel_psd_translation_mm2_s3",
        "values": [1e-3],
    }
    nested = {
        "estimator": {
            "kind": "kalman_cv",
            "name": "kcv",
            "params": {"accel_psd_rotation_rad2_s3": 1e-4},
        },
        "param": "accel_psd_translation_mm2_s3",
        "values": [1e-3],
    }
    with_kind = {**flat, "kind": flat["estimator"]}
    del with_kind["estimator"]
    specs = [
        load_study(tiny_study(tmp_path, sweeps=[s], tracking_plots={}))
        for s in (flat, nested, with_kind)
    ]
    assert specs[0].sweeps == specs[1].sweeps == specs[2].sweeps
    assert [v.key for v in study_variants(specs[1])] == [("static", None), ("kcv", 1e-3)]


def test_the_committed_study_files_are_valid():
    root = Path(__file__).parents[2] / "scenarios"
    spec = load_study(root / "studies" / "paper_fig1.yaml")  # what mrisim figures runs
    variants = study_variants(spec)
    hankel = [v for v in variants if v.label == "hankel"]
    assert [v.value for v in hankel] == [10, 20, 30, 40, 60, 80, 100]
    assert {v.predict_every for v in variants} == {1}
    assert [v.label for v in variants].count("ukf") == 11 and variants[0].label == "static"
    full = load_study(root / "studies_full" / "paper_fig1_full.yaml")  # all ten windows
    variants = study_variants(full)
    assert [v.value for v in variants if v.label == "hankel"] == list(range(10, 101, 10))
    assert {v.predict_every for v in variants} == {1}
    assert full.duration_s == spec.duration_s == 100.0


@pytest.mark.parametrize(
    ("over", "needle"),
    [
        ({"colour": "red"}, "colour: unknown key"),
        ({"tracking_plots": {"ukf": [0.5]}}, "tracking_plots"),
        ({"tracking_plots": {"hankel": [10]}}, "not a sweep"),
        (
            {
                "sweeps": [{"estimator": "ukf", "param": "nu", "values": [-1.0]}],
                "tracking_plots": {},
            },
            "sweeps[0].values[0]",
        ),
        (
            {"sweeps": [{"estimator": "nope", "param": "x", "values": [1]}], "tracking_plots": {}},
            "unknown estimator",
        ),
        (
            {
                "sweeps": [{"estimator": "ukf", "param": "no_such", "values": [1.0]}],
                "tracking_plots": {},
            },
            "sweeps[0].values[0]",
        ),
        (
            {"sweeps": [{"estimator": "ukf", "param": "nu", "values": [0.1, 0.1]}]},
            "repeated",
        ),
        (
            {"sweeps": [{"estimator": "ukf", "param": "nu", "values": ["fast"]}]},
            "not a finite number",
        ),
        ({"sample_period_ms": 5.0}, "sample_period_ms: give it once, as tracker.period_ms"),
        ({"tracker": {"sigma_mm": 0.1}}, "tracker: period_ms: required"),
        (
            {"tracker": {"period_ms": 20.0, "latency_jitter_ms": 1.0}},
            "tracker: latency_jitter_ms: not supported",
        ),
        ({"tracker": {"period_ms": -1.0}}, "tracker.period_ms"),
        (
            {"sweeps": [{"estimator": "ukf", "param": "nu", "values": {"logspace": [1, 2]}}]},
            "logspace",
        ),
    ],
)
def test_bad_study_file_is_one_line_naming_file_and_field(tmp_path, over, needle):
    path = tiny_study(tmp_path, **over)
    out = tmp_path / "out"
    with pytest.raises(MrisimInputError) as err:
        run_study(path, out_dir=out, progress=False)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg and needle in msg
    assert not out.exists() and list(tmp_path.iterdir()) == [path]


def test_missing_trace_file_and_non_mapping(tmp_path):
    path = tiny_study(
        tmp_path,
        traces=[{"name": "r", "motion": [{"type": "replay", "file": "nope.csv"}]}],
        tracking_plots={},
    )
    with pytest.raises(MrisimInputError, match=r"traces\[0\]\.motion\[0\]\.file"):
        run_study(path, out_dir=tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()
    with pytest.raises(MrisimInputError, match="YAML mapping"):
        parse_study([1, 2], source="x.yaml")
    with pytest.raises(MrisimInputError, match="not found"):
        load_study(tmp_path / "absent.yaml")


def test_a_plugin_beside_the_study_file_is_found_there(tmp_path):
    """``module:Class`` is imported from the study file's folder, also in worker processes."""
    folder = tmp_path / "study"
    folder.mkdir()
    shutil.copy(Path(__file__).parents[1] / "plugin_estimator.py", folder / "study_side_plugin.py")
    path = tiny_study(
        folder,
        references=["static", {"kind": "study_side_plugin:FirstSample", "name": "first"}],
        sweeps=[{"estimator": "study_side_plugin:FirstSample", "param": "scale", "values": [2.0]}],
        tracking_plots={},
    )
    spec = load_study(path)
    assert [v.key for v in study_variants(spec)] == [
        ("static", None),
        ("first", None),
        ("first_sample", 2.0),  # the class's name attribute
    ]
    summary = run_study(path, out_dir=tmp_path / "out", workers=2, progress=False)
    assert [r["estimator"] for r in summary["rows"]] == ["static", "first", "first_sample"]
    bad = tiny_study(
        folder,
        sweeps=[{"estimator": "study_side_plugin:FirstSample", "param": "scale", "values": [-1.0]}],
        tracking_plots={},
    )
    with pytest.raises(MrisimInputError, match=r"sweeps\[0\]\.values\[0\].*scale must be positive"):
        load_study(bad)
