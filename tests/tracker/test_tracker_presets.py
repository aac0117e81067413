"""Tracker presets and the realistic-tracker keys of a scenario: loading and validation."""

import numpy as np
import pytest

from mrisim.errors import MrisimInputError
from mrisim.run.builder import check_scenario
from mrisim.scenario import load_scenario, parse_scenario
from mrisim.tracker.presets import TrackerPreset, list_presets, load_preset


def test_every_shipped_preset_is_valid_cited_and_usable():
    names = list_presets()
    assert {"paper_em", "optical_marker", "markerless_surface"} <= set(names)
    for name in names:
        preset = load_preset(name)
        assert set(preset.tracker) == set(preset.sources) | set(preset.illustrative)
        spec = parse_scenario({"estimators": ["static"], "tracker": {"preset": name}}).tracker
        config = spec.to_config(5.0)
        b_rank = np.linalg.matrix_rank(
            np.vstack(
                [
                    np.c_[config.points_mm.T, np.ones(config.points_mm.shape[1])],
                    np.c_[config.vectors.T, np.zeros(config.vectors.shape[1])],
                ]
            )
        )
        assert b_rank == 4, f"{name}: the points and vectors must fix a pose (B of rank 12)"


def test_the_paper_preset_has_the_papers_sigmas():
    spec = parse_scenario({"estimators": ["static"], "tracker": {"preset": "paper_em"}}).tracker
    assert spec.sigma_mm == 0.1 and spec.sigma_vectors == 0.1
    assert spec.period_ms is None and spec.latency_ms is None


def test_a_scenario_overrides_a_presets_keys():
    spec = parse_scenario(
        {"estimators": ["static"], "tracker": {"preset": "optical_marker", "sigma_mm": 0.05}}
    ).tracker
    assert spec.preset == "optical_marker"
    assert spec.sigma_mm == 0.05
    assert spec.period_ms == 12.5  # the preset's
    assert spec.calibration_error.rot_deg == (0.1, -0.1, 0.1)


def test_a_preset_must_cite_or_mark_every_key():
    base = {"name": "x", "description": "d", "kind": "k", "tracker": {"sigma_mm": 0.1}}
    with pytest.raises(ValueError, match="tracker.sigma_mm: cite its source"):
        TrackerPreset.model_validate(base)
    with pytest.raises(ValueError, match="both cited"):
        TrackerPreset.model_validate(
            {**base, "sources": {"sigma_mm": "s"}, "illustrative": ["sigma_mm"]}
        )
    with pytest.raises(ValueError, match="not a key"):
        TrackerPreset.model_validate({**base, "sources": {"sigma_mm": "s", "period_ms": "p"}})
    TrackerPreset.model_validate({**base, "illustrative": ["sigma_mm"]})


@pytest.mark.parametrize(
    ("tracker", "needle"),
    [
        (
            {"preset": "no_such_tracker"},
            "tracker: preset: unknown tracker preset 'no_such_tracker'",
        ),
        ({"noise_correlation_ms": -1.0}, "tracker.noise_correlation_ms"),
        ({"correlated_fraction": 0.3}, "correlated_fraction: needs noise_correlation_ms > 0"),
        ({"noise_correlation_ms": 10.0, "correlated_fraction": 1.5}, "tracker.correlated_fraction"),
        ({"noise_anisotropy": [1.0, 0.0, 2.0]}, "tracker.noise_anisotropy"),
        ({"noise_anisotropy": [1.0, 2.0]}, "tracker.noise_anisotropy"),
        ({"frame_rot_deg": [0.0, ".nan", 0.0]}, "tracker.frame_rot_deg"),
        ({"outlier_probability": 1.0}, "tracker.outlier_probability"),
        ({"outlier_mm": -5.0}, "tracker.outlier_mm"),
        ({"occlusion_ms": 0.0}, "tracker.occlusion_ms"),
        ({"occlusion_rate_hz": -0.1}, "tracker.occlusion_rate_hz"),
        ({"sample_jitter_ms": -1.0}, "tracker.sample_jitter_ms"),
        ({"latency_jitter_ms": ".inf"}, "tracker.latency_jitter_ms"),
        ({"clock_offset_ms": ".nan"}, "tracker.clock_offset_ms"),
        ({"calibration_error": {"rot_deg": [45.0, 0.0, 0.0]}}, "calibration_error.rot_deg"),
        ({"calibration_error": {"translation_mm": [1.0, 2.0]}}, "calibration_error.translation_mm"),
        ({"calibration_error": {"rot": [1.0, 0.0, 0.0]}}, "calibration_error.rot: unknown key"),
        ({"latency_jitter": 2.0}, "tracker.latency_jitter: unknown key"),
    ],
)
def test_bad_tracker_keys_are_one_line_naming_the_field(
    write_yaml, small_scenario, tracker, needle
):
    small_scenario["tracker"] = tracker
    path = write_yaml(small_scenario)
    text = path.read_text().replace("'.nan'", ".nan").replace("'.inf'", ".inf")
    path.write_text(text)
    with pytest.raises(MrisimInputError) as info:
        check_scenario(load_scenario(path))
    message = str(info.value)
    assert "\n" not in message and str(path) in message and needle in message


def test_the_realistic_keys_reach_the_tracker_config():
    spec = parse_scenario(
        {
            "estimators": ["static"],
            "tracker": {
                "noise_correlation_ms": 20.0,
                "correlated_fraction": 0.25,
                "noise_anisotropy": [1.0, 2.0, 3.0],
                "frame_rot_deg": [0.0, 0.0, 90.0],
                "outlier_probability": 0.01,
                "outlier_mm": 4.0,
                "occlusion_rate_hz": 0.5,
                "occlusion_ms": 150.0,
                "sample_jitter_ms": 0.5,
                "latency_jitter_ms": 2.0,
                "clock_offset_ms": -3.0,
                "calibration_error": {
                    "rot_deg": [0.0, 0.0, 1.0],
                    "translation_mm": [1.0, 0.0, 0.0],
                },
            },
        }
    ).tracker
    c = spec.to_config(5.0)
    assert c.noise.correlation_s == 0.02 and c.noise.correlated_fraction == 0.25
    assert np.allclose(c.noise.frame_rotation @ [1, 0, 0], [0, 1, 0])
    assert c.outliers.probability == 0.01 and c.outliers.magnitude_mm == 4.0
    assert c.occlusions.rate_hz == 0.5 and c.occlusions.mean_duration_s == 0.15
    assert c.timing.sample_jitter_s == 0.0005 and c.timing.latency_jitter_s == 0.002
    assert c.timing.clock_offset_s == -0.003
    assert np.isclose(
        np.degrees(np.arctan2(c.calibration.rotation[1, 0], c.calibration.rotation[0, 0])), 1.0
    )
    assert np.allclose(c.calibration.translation_mm, [1.0, 0.0, 0.0])
    # The defaults are the ideal tracker.
    ideal = parse_scenario({"estimators": ["static"]}).tracker.to_config(5.0)
    assert ideal.calibration.is_identity and not ideal.noise.correlated and ideal.noise.isotropic
    assert not ideal.outliers.active and not ideal.occlusions.active
