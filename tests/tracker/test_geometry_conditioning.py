"""The tracker geometry check bounds the observation matrix's condition number (samples.py)."""

from __future__ import annotations

import numpy as np
import pytest

from mrisim.tracker.presets import list_presets, load_preset
from mrisim.tracker.samples import MAX_CONDITION, condition_number, geometry_problem
from mrisim.tracker.spec import TrackerSpec


def nearly_collinear(offset_mm: float) -> np.ndarray:
    return np.array(
        [[10.0, 20.0, 30.0], [50.0, 20.0, 30.0], [100.0, 20.0 + offset_mm, 30.0],
         [150.0, 20.0, 30.0 + offset_mm]]
    ).T  # fmt: skip


@pytest.mark.parametrize("offset_mm", [1e-9, 1e-3])
@pytest.mark.parametrize("vectors", [np.zeros((3, 0)), np.array([[1.0], [0.0], [0.0]])])
def test_points_collinear_within_a_micron_are_refused_with_the_reason(offset_mm, vectors):
    points = nearly_collinear(offset_mm)
    problem = geometry_problem(points, vectors)
    assert problem is not None
    assert "ill-conditioned" in problem and "amplify the tracker noise" in problem


def test_points_spread_by_millimetres_pass():
    assert geometry_problem(nearly_collinear(10.0), np.zeros((3, 0))) is None


@pytest.mark.parametrize("offset_mm", [1e-9, 1e-3])
def test_collinear_along_an_axis_through_the_origin_is_refused(offset_mm):
    # the geometry: a column-normalised B hides it (each column rescaled to unit)
    line = np.array([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [100.0, offset_mm, 0.0],
                     [150.0, 0.0, offset_mm]]).T  # fmt: skip
    assert "ill-conditioned" in geometry_problem(line, np.zeros((3, 0)))


def test_the_condition_number_depends_on_shape_only():
    rng = np.random.default_rng(0)
    points = rng.normal(0.0, 40.0, (3, 5))
    c = condition_number(points, np.zeros((3, 0)))
    assert condition_number(points * 7.0 + 300.0, np.zeros((3, 0))) == pytest.approx(c, rel=1e-9)


def test_every_preset_is_well_below_the_bound():
    for name in list_presets():
        config = TrackerSpec.model_validate(load_preset(name).tracker).to_config(5.0)
        assert condition_number(config.points_mm, config.vectors) < MAX_CONDITION / 100, name
