"""The rigid 6-DOF fit against a generic least-squares solver and exact data."""

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from mrisim.estimators.rigid_fit import rigid_fit
from mrisim.tracker.samples import default_points_mm, default_vectors, observation_matrix

P0, V0 = default_points_mm(), default_vectors()
B = observation_matrix(P0, V0)


def _state(rot, d):
    return np.concatenate([rot.reshape(9, order="F"), d])


def _reference(y, sigma):
    """scipy's least_squares over the rotation vector and translation (a generic solver)."""
    ok = np.isfinite(y)

    def residual(p):
        rot = Rotation.from_rotvec(p[:3]).as_matrix()
        return ((y - B @ _state(rot, p[3:])) / sigma)[ok]

    sol = least_squares(residual, np.zeros(6), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return Rotation.from_rotvec(sol.x[:3]).as_matrix(), sol.x[3:]


@pytest.mark.parametrize("seed", range(6))
def test_matches_a_generic_solver_with_missing_entries_and_unequal_sigmas(seed):
    rng = np.random.default_rng(seed)
    rot = Rotation.from_rotvec(rng.normal(size=3) * 0.2).as_matrix()
    d = rng.normal(size=3) * 3
    sigma = np.concatenate([rng.uniform(0.05, 0.2, 12), rng.uniform(0.005, 0.02, 6)])
    y = B @ _state(rot, d) + rng.normal(size=18) * sigma
    y[rng.random(18) < 0.15 * (seed % 3)] = np.nan
    fit = rigid_fit(y, P0, V0, sigma)
    ref_rot, ref_d = _reference(y, sigma)
    assert np.abs(fit.pose.rotation - ref_rot).max() < 1e-7
    assert np.abs(fit.pose.translation_mm - ref_d).max() < 1e-5


def test_exact_data_is_recovered_exactly_and_the_closed_form_needs_no_iteration():
    rot = Rotation.from_euler("xyz", [20, -10, 35], degrees=True).as_matrix()
    d = np.array([3.0, -4.0, 5.0])
    y = B @ _state(rot, d)
    fit = rigid_fit(y, P0, V0, np.full(18, 0.1))
    assert fit.iterations == 0  # complete, isotropic: Horn/Kabsch is the minimiser
    assert np.allclose(fit.pose.rotation, rot, atol=1e-12)
    assert np.allclose(fit.pose.translation_mm, d, atol=1e-10)
    y[[1, 7, 14]] = np.nan
    partial = rigid_fit(y, P0, V0, np.full(18, 0.1))
    assert partial.iterations > 0
    assert np.allclose(partial.pose.rotation, rot, atol=1e-9)
    assert np.allclose(partial.pose.translation_mm, d, atol=1e-7)


def test_undetermined_samples_give_none():
    y = B @ _state(np.eye(3), np.zeros(3))
    only_one_point = np.full(18, np.nan)
    only_one_point[:3] = y[:3]
    assert rigid_fit(only_one_point, P0, V0, np.full(18, 0.1)) is None
    # Two points and no vectors leave the rotation about their line free.
    two = np.full(18, np.nan)
    two[:6] = y[:6]
    assert rigid_fit(two, P0, V0, np.full(18, 0.1)) is None
    assert rigid_fit(np.full(18, np.nan), P0, V0, np.full(18, 0.1)) is None


def test_the_covariance_matches_the_scatter_of_the_fits():
    """Monte Carlo: the inverse information is the covariance of [omega; d] to first order."""
    rng = np.random.default_rng(9)
    rot = Rotation.from_euler("xyz", [5, 3, -4], degrees=True).as_matrix()
    sigma = np.r_[np.full(12, 0.1), np.full(6, 0.01)]
    clean = B @ _state(rot, np.array([1.0, 2.0, 3.0]))
    clean[4] = np.nan
    deltas = []
    for _ in range(800):
        fit = rigid_fit(clean + rng.normal(size=18) * sigma, P0, V0, sigma)
        omega = Rotation.from_matrix(fit.pose.rotation @ rot.T).as_rotvec()
        deltas.append(np.r_[omega, fit.pose.translation_mm - [1.0, 2.0, 3.0]])
    scatter = np.cov(np.array(deltas).T)
    predicted = fit.covariance
    assert np.allclose(np.diag(scatter), np.diag(predicted), rtol=0.15)
