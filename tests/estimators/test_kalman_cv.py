"""Tests of the kalman_cv estimator against independent references.

References: Monte Carlo static fits, Van Loan's matrix exponential for the
discretised process noise, scipy's discrete algebraic Riccati solver, the
closed-form steady state of a scalar random-walk Kalman filter, hand-made
trajectories.
"""

import numpy as np
import pytest
from estimator_checks import assert_valid_rotations, run
from scipy.linalg import expm, solve_discrete_are
from scipy.spatial.transform import Rotation

from mrisim.errors import MrisimInputError
from mrisim.estimators import build_estimator, registered_names
from mrisim.estimators.filters.kalman_cv import (
    KalmanCvEstimator,
    cv_process_noise,
    cv_transition,
    static_fit_pose_covariance,
)
from mrisim.estimators.static import static_fit
from mrisim.geometry.so3 import rotation_angle_deg
from mrisim.tracker.model import TrackerConfig, simulate_tracking
from mrisim.tracker.samples import TrackerSample

PERIOD_S = 0.005


class Still:
    """No motion."""

    def rotations_translations(self, t_s):
        n = len(t_s)
        return np.repeat(np.eye(3)[None], n, axis=0), np.zeros((n, 3))


class Ramp:
    """Constant-velocity translation (mm/s), no rotation."""

    def __init__(self, velocity_mm_s):
        self.v = np.asarray(velocity_mm_s, dtype=float)

    def rotations_translations(self, t_s):
        n = len(t_s)
        return np.repeat(np.eye(3)[None], n, axis=0), np.outer(t_s, self.v)


class Turn:
    """A 20-degree turn about a tilted axis over 0.5 s with a 3.7 mm shift, then still."""

    def rotations_translations(self, t_s):
        frac = np.clip(np.asarray(t_s) / 0.5, 0.0, 1.0)
        axis = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
        rot = Rotation.from_rotvec(np.outer(np.radians(20.0) * frac, axis)).as_matrix()
        return rot.reshape(-1, 3, 3), np.outer(frac, [3.0, -2.0, 1.0])


def test_registered_and_validated():
    assert "kalman_cv" in registered_names()
    est = build_estimator("kalman_cv", {"accel_psd_translation_mm2_s3": 1.0})
    assert isinstance(est, KalmanCvEstimator)
    for bad in (
        {"accel_psd_rotation_rad2_s3": -1.0},
        {"accel_psd_translation_mm2_s3": "fast"},
        {"initial_translation_rate_var_mm2_s2": 0.0},
        {"recentre_deg": -1.0},
    ):
        key = next(iter(bad))
        with pytest.raises(ValueError, match=key):
            KalmanCvEstimator(**bad)
        with pytest.raises(MrisimInputError, match=key):
            build_estimator("kalman_cv", bad)


def test_static_fit_covariance_matches_monte_carlo():
    # Rotated, shifted pose; unequal point and vector noise; one missing row.
    rng = np.random.default_rng(0)
    cfg = TrackerConfig(sigma_points_mm=0.2, sigma_vectors=0.05, reference="geometry")
    rot = Rotation.from_rotvec([0.1, -0.2, 0.15]).as_matrix()
    d = np.array([1.0, 2.0, -3.0])

    class Fixed:
        def rotations_translations(self, t_s):
            return np.repeat(rot[None], len(t_s), axis=0), np.repeat(d[None], len(t_s), axis=0)

    setup, samples = simulate_tracking(Fixed(), cfg, 2999 * PERIOD_S, rng)
    b, sig = setup.observation_matrix, setup.noise_sigma
    errs = []
    for s in samples:
        y = s.y.copy()
        y[4] = np.nan
        f = static_fit(y, b, weights=1 / sig)
        w = Rotation.from_matrix(f.rotation @ rot.T).as_rotvec()
        errs.append(np.concatenate([w, f.translation_mm - d]))
    mc = np.cov(np.array(errs).T)
    measured = np.ones(b.shape[0], dtype=bool)
    measured[4] = False
    cov = static_fit_pose_covariance(rot, b, sig, measured)
    scale = np.sqrt(np.outer(np.diag(cov), np.diag(cov)))
    assert np.all(np.abs(mc - cov) / scale < 0.1), np.abs(mc - cov) / scale


def test_process_noise_is_the_exact_discretisation():
    # Van Loan: expm([[-A, G Qc G^T], [0, A^T]] dt) gives Q = F (upper-right block).
    dt, psd = 0.013, np.array([1e-3, 2e-3, 3e-3, 5.0, 10.0, 20.0])
    a = np.zeros((12, 12))
    a[:6, 6:] = np.eye(6)
    gqg = np.zeros((12, 12))
    gqg[6:, 6:] = np.diag(psd)
    m = expm(np.block([[-a, gqg], [np.zeros((12, 12)), a.T]]) * dt)
    f = m[12:, 12:].T
    np.testing.assert_allclose(cv_transition(dt), f, atol=1e-14)
    np.testing.assert_allclose(cv_process_noise(dt, psd), f @ m[:12, 12:], rtol=1e-9, atol=1e-18)


def test_steady_state_covariance_solves_the_riccati_equation():
    # Noise-free samples at the identity keep the measurement covariance fixed,
    # so the filter's covariance must converge to the DARE solution.
    cfg = TrackerConfig(reference="geometry")
    setup, _ = simulate_tracking(Still(), cfg, 0.0, np.random.default_rng(1))
    b, sig = setup.observation_matrix, setup.noise_sigma
    y = b @ np.concatenate([np.eye(3).reshape(9, order="F"), np.zeros(3)])
    samples = [TrackerSample(k * PERIOD_S, (k + 1) * PERIOD_S, y) for k in range(600)]
    est = KalmanCvEstimator()
    run(est, setup, samples)
    r = static_fit_pose_covariance(np.eye(3), b, sig, np.ones(b.shape[0], dtype=bool))
    psd = np.array([1e-3] * 3 + [10.0] * 3)  # the defaults
    f, q = cv_transition(PERIOD_S), cv_process_noise(PERIOD_S, psd)
    h = np.hstack([np.eye(6), np.zeros((6, 6))])
    prior = solve_discrete_are(f.T, h.T, q, r)
    post = prior - prior @ h.T @ np.linalg.solve(h @ prior @ h.T + r, h @ prior)
    np.testing.assert_allclose(est.covariance, post, rtol=1e-6, atol=1e-6 * np.abs(post).max())


def test_constant_velocity_ramp_has_no_lag_unlike_a_random_walk_filter():
    v = np.array([8.0, -4.0, 2.0])
    cfg = TrackerConfig(reference="geometry")
    setup, samples = simulate_tracking(Ramp(v), cfg, 3.0, np.random.default_rng(2))
    poses = run(KalmanCvEstimator(), setup, samples, horizon=1)
    t_pred = np.array([s.t_s for s in samples]) + PERIOD_S
    err = np.array([p.translation_mm for p in poses]) - np.outer(t_pred, v)
    steady = err[201:]  # 400 samples after a 1 s burn-in
    # Hand computation for a random-walk filter with nu = 1e-4 mm^2 per period
    # (the ukf default) on the same fits: steady prior variance
    # P = (q + sqrt(q^2 + 4 q r)) / 2, gain K = P / (P + r); on a ramp its
    # one-period-ahead prediction lags by v T / K.
    r = np.diag(
        static_fit_pose_covariance(
            np.eye(3), setup.observation_matrix, setup.noise_sigma, np.ones(18, dtype=bool)
        )
    )[3:]
    q = 1e-4
    p = (q + np.sqrt(q**2 + 4 * q * r)) / 2
    lag_rw = np.abs(v) * PERIOD_S * (p + r) / p
    bias = steady.mean(axis=0)
    batch_se = steady.reshape(10, -1, 3).mean(axis=1).std(axis=0, ddof=1) / np.sqrt(10)
    assert np.all(np.abs(bias) < 5 * batch_se + 2e-3), (bias, batch_se)
    assert np.linalg.norm(bias) < 0.1 * np.linalg.norm(lag_rw), (bias, lag_rw)


def test_predict_does_not_disturb_the_filter():
    setup, samples = simulate_tracking(Turn(), TrackerConfig(), 0.6, np.random.default_rng(3))
    a, b = KalmanCvEstimator(recentre_deg=2.0), KalmanCvEstimator(recentre_deg=2.0)
    a.reset(setup)
    b.reset(setup)
    for s in samples:
        a.update(s)
        b.update(s)
        for h in (0.5, 1.0, 3.0, 40.0):
            b.predict(s.t_s + h * PERIOD_S)
    assert np.array_equal(a.state, b.state) and np.array_equal(a.covariance, b.covariance)


def test_prediction_extrapolates_with_the_velocity():
    setup, samples = simulate_tracking(
        Ramp([8.0, -4.0, 2.0]), TrackerConfig(), 1.0, np.random.default_rng(4)
    )
    est = KalmanCvEstimator()
    run(est, setup, samples)
    x, t_n = est.state, samples[-1].t_s
    for h in (0.0, 1.0, 2.5):
        p = est.predict(t_n + h * PERIOD_S)
        np.testing.assert_allclose(p.translation_mm, x[3:6] + h * PERIOD_S * x[9:12], atol=1e-12)


@pytest.mark.parametrize("recentre_deg", [10.0, None])
def test_twenty_degree_turn_stays_a_rotation_and_is_tracked(recentre_deg):
    setup, samples = simulate_tracking(Turn(), TrackerConfig(), 1.0, np.random.default_rng(5))
    est = KalmanCvEstimator(recentre_deg=recentre_deg)
    poses = run(est, setup, samples)
    assert_valid_rotations(poses)
    rot, d = Turn().rotations_translations(np.array([samples[-1].t_s + PERIOD_S]))
    assert rotation_angle_deg(poses[-1].rotation, rot[0]) < 0.3
    assert np.linalg.norm(poses[-1].translation_mm - d[0]) < 0.3
    assert np.allclose(est.reference_rotation, np.eye(3)) == (recentre_deg is None)


def test_missing_rows_long_dropouts_and_undetermined_samples():
    cfg = TrackerConfig(dropout_probability=0.1)
    setup, samples = simulate_tracking(Turn(), cfg, 1.5, np.random.default_rng(6))
    nan = np.full_like(samples[0].y, np.nan)
    for k in list(range(60, 160)) + [200]:  # a 0.5 s dropout and one empty sample
        samples[k] = TrackerSample(samples[k].t_s, samples[k].arrival_s, nan)
    assert_valid_rotations(run(KalmanCvEstimator(), setup, samples))
    # A sample with only two points does not determine the pose: time advances
    # (the covariance grows by the process noise) without an update.
    est = KalmanCvEstimator()
    est.reset(setup)
    for s in samples[:30]:
        est.update(s)
    p_before = est.covariance
    y = samples[30].y.copy()
    y[6:] = np.nan
    est.update(TrackerSample(samples[30].t_s, samples[30].arrival_s, y))
    f = cv_transition(PERIOD_S)
    q = cv_process_noise(PERIOD_S, np.array([1e-3] * 3 + [10.0] * 3))
    np.testing.assert_allclose(est.covariance, f @ p_before @ f.T + q, rtol=1e-12, atol=1e-15)
