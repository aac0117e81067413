"""Helpers shared by the estimator tests (imported as a plain module from tests/)."""

import numpy as np


def run(est, setup, samples, horizon=1):
    """Feed all samples; return the poses predicted ``horizon`` periods after each one."""
    est.reset(setup)
    poses = []
    for s in samples:
        est.update(s)
        poses.append(est.predict(s.t_s + horizon * setup.period_s))
    return poses


def assert_valid_rotations(poses):
    """Every pose is finite and its rotation is in SO(3)."""
    for p in poses:
        assert np.all(np.isfinite(p.rotation)) and np.all(np.isfinite(p.translation_mm))
        assert np.allclose(p.rotation.T @ p.rotation, np.eye(3), atol=1e-9)
        assert np.isclose(np.linalg.det(p.rotation), 1.0)
