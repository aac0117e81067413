"""Helpers shared by the estimator tests (imported as a plain module from tests/)."""

from dataclasses import replace

import numpy as np

from mrisim.estimators.feed import track
from mrisim.geometry.pose import Pose
from mrisim.tracker.samples import TrackerSample


def run(est, setup, samples, horizon=1):
    """The poses predicted ``horizon`` periods after each sample, by the one feeding rule.

    Each sample is delivered ``horizon`` periods after it was taken (its
    latency) and the estimator is asked for the pose at that moment, so it
    predicts ``horizon`` periods ahead of its newest sample (0: at it).
    """
    lag_s = horizon * setup.period_s
    delayed = [TrackerSample(s.t_s, s.t_s + lag_s, s.y) for s in samples]
    times_s = [s.arrival_s for s in delayed]
    rot, d, _ = track(est, replace(setup, latency_s=lag_s), delayed, times_s)
    return [Pose(r, t) for r, t in zip(rot, d, strict=True)]


def assert_valid_rotations(poses):
    """Every pose is finite and its rotation is in SO(3)."""
    for p in poses:
        assert np.all(np.isfinite(p.rotation)) and np.all(np.isfinite(p.translation_mm))
        assert np.allclose(p.rotation.T @ p.rotation, np.eye(3), atol=1e-9)
        assert np.isclose(np.linalg.det(p.rotation), 1.0)
