"""The interior-point window solver against independent references.

Finite differences for the nuclear norm's gradient and Hessian, the
variational form for the majoriser, cvxpy (CLARABEL) and the ADMM at a tight
tolerance for the window problem.
"""

from __future__ import annotations

import numpy as np
import pytest

from mrisim.estimators.hankel import HankelEstimator, feasible_bounds, solve_window
from mrisim.estimators.hankel.ipm import nuclear_value_grad_hess
from mrisim.estimators.hankel.options import AdmmOptions
from mrisim.estimators.hankel.reference import cvxpy_window
from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import rotation_angle_deg
from mrisim.tracker.model import TrackerConfig, simulate_tracking
from tests.estimators.test_hankel_solver import (
    RandomSmoothMotion,
    _hankel_textbook,
    _tracker_window,
)


def test_gradient_and_hessian_match_finite_differences():
    rng = np.random.default_rng(11)
    z = rng.standard_normal((3, 9))
    value, grad, hess = nuclear_value_grad_hess(z)
    assert np.isclose(value, np.linalg.svd(_hankel_textbook(z), compute_uv=False).sum())
    step = 1e-6
    for _ in range(3):
        d = rng.standard_normal(z.shape)
        f_p, g_p, _ = nuclear_value_grad_hess(z + step * d, hessian=False)
        f_m, g_m, _ = nuclear_value_grad_hess(z - step * d, hessian=False)
        assert np.isclose((f_p - f_m) / (2 * step), np.sum(grad * d), rtol=1e-6)
        hd = ((g_p - g_m) / (2 * step)).T.ravel()
        np.testing.assert_allclose(hess @ d.T.ravel(), hd, atol=1e-6 * np.abs(hd).max())


def test_majoriser_is_the_variational_form_and_dominates():
    rng = np.random.default_rng(12)
    z = rng.standard_normal((2, 11))
    _, _, hess = nuclear_value_grad_hess(z)
    _, _, major = nuclear_value_grad_hess(z, majoriser_weight=1.0)
    h = _hankel_textbook(z)
    s_inv = np.linalg.inv(np.real(_sqrtm_psd(h.T @ h)))
    d = rng.standard_normal(z.shape)
    dd = _hankel_textbook(d)
    assert np.isclose(d.T.ravel() @ major @ d.T.ravel(), np.trace(dd @ s_inv @ dd.T))
    assert np.linalg.eigvalsh(major - hess).min() > -1e-9
    assert np.linalg.eigvalsh(hess).min() > -1e-9  # convex
    assert abs(z.T.ravel() @ hess @ z.T.ravel()) < 1e-9 * np.abs(hess).max()  # homogeneous


def _sqrtm_psd(a):
    lam, v = np.linalg.eigh(a)
    return (v * np.sqrt(np.maximum(lam, 0))) @ v.T


def _check_against(res, y, b, eps, x_ref, obj_ref, w, *, pose_tol=0.01):
    assert abs(res.objective - obj_ref) <= 1e-4 * obj_ref
    for col in (w, w + 1):  # denoised newest sample and the prediction
        p, q = Pose.from_state_vector(res.x[:, col]), Pose.from_state_vector(x_ref[:, col])
        assert rotation_angle_deg(p.rotation, q.rotation) < pose_tol
        assert np.abs(p.translation_mm - q.translation_mm).max() < pose_tol
    ok = np.isfinite(y)
    viol = np.abs(b @ res.x[:, : w + 1] - y.T).T - eps
    assert viol[ok].max() <= 1e-6 * np.abs(y[ok]).max()


@pytest.mark.parametrize("seed", [3, 4])
def test_ipm_matches_cvxpy_on_tracker_window(seed):
    w = 6
    y, b, sigma = _tracker_window(seed, w)
    eps = feasible_bounds(y, b, sigma)
    x_ref, obj_ref = cvxpy_window(y, b, eps, 1)
    res = solve_window(y, b, sigma, 1, solver="ipm")
    assert res.converged and res.iterations <= 60  # no hand-over to the ADMM
    _check_against(res, y, b, eps, x_ref, obj_ref, w)


@pytest.mark.parametrize("seed", [5, 6])
def test_ipm_matches_tight_admm_at_w20(seed):
    w = 20
    y, b, sigma = _tracker_window(seed, w)
    ref = solve_window(y, b, sigma, 1, options=AdmmOptions(tol=1e-8, max_iter=300_000))
    assert ref.converged
    res = solve_window(y, b, sigma, 1, solver="ipm")
    assert res.converged and res.iterations <= 60
    _check_against(res, y, b, ref.eps, ref.x, ref.objective, w, pose_tol=0.002)


def test_ipm_identity_window_matches_cvxpy():
    """Problem (6) of the paper (B = identity) with missing entries and h = 2."""
    rng = np.random.default_rng(5)
    w = 20
    t = np.arange(w + 1)
    y = np.stack([np.sin(0.4 * t), np.cos(0.25 * t) + 0.3 * np.sin(1.1 * t)], axis=1)
    y += rng.normal(0, 0.05, y.shape)
    y[[3, 11], [0, 1]] = np.nan
    x_ref, obj_ref = cvxpy_window(y, np.eye(2), 0.05, 2)
    res = solve_window(y, np.eye(2), 0.05, 2, solver="ipm")
    assert res.x.shape == (2, w + 3)
    assert abs(res.objective - obj_ref) <= 1e-4 * obj_ref
    np.testing.assert_allclose(res.x[:, -2:], x_ref[:, -2:], atol=1e-3 * 0.05 * 20)


def test_ipm_estimator_is_deterministic_and_returns_rotations():
    rng = np.random.default_rng(9)
    setup, samples = simulate_tracking(RandomSmoothMotion(rng), TrackerConfig(), 0.2, rng)
    runs = []
    for _ in range(2):
        est = HankelEstimator(window=8, solver="ipm")
        est.reset(setup)
        poses = []
        for s in samples[:20]:
            est.update(s)
            poses.append(est.predict(s.t_s + setup.period_s))
        runs.append(np.array([np.r_[p.rotation.ravel(), p.translation_mm] for p in poses]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.all(np.isfinite(runs[0]))
    rots = runs[0][:, :9].reshape(-1, 3, 3)
    np.testing.assert_allclose(np.linalg.det(rots), 1.0, atol=1e-9)
    np.testing.assert_allclose(
        rots @ rots.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rots.shape), atol=1e-9
    )


def test_unknown_solver_raises():
    with pytest.raises(ValueError, match="solver"):
        HankelEstimator(solver="newton")
    with pytest.raises(ValueError, match="solver"):
        solve_window(np.zeros((4, 3)), np.eye(3), 0.1, 1, solver="newton")


def test_rank_deficient_optimum_hands_over_to_admm_and_stays_exact():
    """Noise-free low-order data: the optimum is rank deficient, where f is not smooth."""
    w = 20
    t = np.arange(w + 2, dtype=np.float64)
    sig = np.stack([np.sin(0.3 * t) + 0.5 * np.cos(0.7 * t + 1), 0.8**t + np.sin(0.3 * t + 2)], 1)
    tight = AdmmOptions(tol=1e-6, max_iter=100_000)
    res = solve_window(sig[: w + 1], np.eye(2), 1e-9, 1, options=tight, solver="ipm")
    np.testing.assert_allclose(res.x[:, -1], sig[-1], atol=1e-6)
    zero = solve_window(np.zeros((7, 3)), np.eye(3), 0.1, 1, solver="ipm")
    assert np.all(np.isfinite(zero.x))


@pytest.mark.parametrize("seed", range(4))
def test_random_windows_give_finite_feasible_rotations(seed):
    rng = np.random.default_rng(100 + seed)
    w = int(rng.choice([4, 8, 12]))
    y, b, sigma = _tracker_window(seed + 20, w, nan_entries=int(rng.integers(0, 20)))
    eps_scale = float(rng.uniform(0.5, 3.0))
    res = solve_window(y, b, eps_scale * sigma, int(rng.integers(1, 4)), solver="ipm")
    assert np.all(np.isfinite(res.x))
    rot = Pose.from_state_vector(res.x[:, -1]).rotation
    assert np.isclose(np.linalg.det(rot), 1.0)
    ok = np.isfinite(y)
    viol = np.abs(b @ res.x[:, : w + 1] - y.T).T - res.eps
    assert viol[ok].max() <= 1e-6 * np.abs(y[ok]).max()
