"""Tests of the ukf estimator against independent references.

References: a closed-form linear Kalman filter written here, the chi-square
distribution of the NEES, scipy's nonlinear least squares per sample, finite
differences of scipy rotations, and the static fits.
"""

import numpy as np
import pytest
from estimator_checks import assert_valid_rotations, run
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from mrisim.errors import MrisimInputError
from mrisim.estimators import build_estimator, registered_names
from mrisim.estimators.filters.ukf import UkfEstimator
from mrisim.estimators.static import static_fit
from mrisim.geometry.so3 import rotation_angle_deg, so3_left_jacobian
from mrisim.tracker.model import TrackerConfig, simulate_tracking
from mrisim.tracker.samples import TrackerSample, TrackerSetup

PERIOD_S = 0.005


class Still:
    """No motion."""

    def rotations_translations(self, t_s):
        n = len(t_s)
        return np.repeat(np.eye(3)[None], n, axis=0), np.zeros((n, 3))


class Turn:
    """A 20-degree turn about a tilted axis over 0.5 s with a 3.7 mm shift, then still."""

    def rotations_translations(self, t_s):
        frac = np.clip(np.asarray(t_s) / 0.5, 0.0, 1.0)
        axis = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
        rot = Rotation.from_rotvec(np.outer(np.radians(20.0) * frac, axis)).as_matrix()
        return rot.reshape(-1, 3, 3), np.outer(frac, [3.0, -2.0, 1.0])


class RandomWalk:
    """Truth drawn from the filter's model: ``R <- expm(S(g_w)) R``, ``d <- d + g_d``."""

    def __init__(self, n_steps, nu_rot, nu_tr, rng):
        g = rng.standard_normal((n_steps, 6)) * np.sqrt([nu_rot] * 3 + [nu_tr] * 3)
        g[0] = 0.0
        self.rot = [np.eye(3)]
        for k in range(1, n_steps):
            self.rot.append(Rotation.from_rotvec(g[k, :3]).as_matrix() @ self.rot[-1])
        self.rot = np.array(self.rot)
        self.d = np.cumsum(g[:, 3:], axis=0)

    def rotations_translations(self, t_s):
        k = np.rint(np.asarray(t_s) / PERIOD_S).astype(int)
        return self.rot[k], self.d[k]


def test_registered_and_validated():
    assert "ukf" in registered_names()
    assert isinstance(build_estimator("ukf", {"nu": 1e-6, "recentre_deg": None}), UkfEstimator)
    for bad in (
        {"nu": -1.0},
        {"nu": "x"},
        {"alpha": 0.0},
        {"kappa": -7.0},
        {"initial_translation_var_mm2": float("nan")},
        {"recentre_deg": 120.0},
        {"nu_rotation_rad2": 0.0},
    ):
        key = next(iter(bad))
        with pytest.raises(ValueError, match=key):
            UkfEstimator(**bad)
        with pytest.raises(MrisimInputError, match=key):
            build_estimator("ukf", bad)
    with pytest.raises(RuntimeError, match="reset"):
        UkfEstimator().predict(0.0)


def test_linear_case_equals_textbook_kalman_filter():
    # Markers at the rotation centre and no vectors: y = [d; d; d], so h is
    # linear (rotation unobservable, held at the identity) and the UKF must be
    # the linear Kalman filter on x = [w; d], F = I, Q = nu I, H = [0, 1_3 x I3].
    rng = np.random.default_rng(0)
    n_pts, nu, sigma = 3, 2e-3, 0.1
    setup = TrackerSetup(
        points_mm=np.zeros((3, n_pts)),
        vectors=np.zeros((3, 0)),
        sigma_points_mm=sigma,
        sigma_vectors=sigma,
        period_s=PERIOD_S,
        latency_s=PERIOD_S,
    )
    d_true = np.cumsum(rng.standard_normal((120, 3)) * np.sqrt(nu), axis=0)
    ys = np.tile(d_true, n_pts) + sigma * rng.standard_normal((120, 3 * n_pts))
    ys[rng.random(ys.shape) < 0.2] = np.nan
    ys[50:55] = np.nan  # a few all-missing samples
    h_full = np.hstack([np.zeros((3 * n_pts, 3)), np.tile(np.eye(3), (n_pts, 1))])

    p_rot, p_tr = 1e-3, 4.0
    est = UkfEstimator(
        nu=nu, initial_rotation_var_rad2=p_rot, initial_translation_var_mm2=p_tr, recentre_deg=0
    )
    est.reset(setup)
    x = np.zeros(6)
    p = np.diag([p_rot] * 3 + [p_tr] * 3)
    for k, y in enumerate(ys):
        if k > 0:
            p = p + nu * np.eye(6)
        ok = np.isfinite(y)
        if ok.any():
            h = h_full[ok]
            s = h @ p @ h.T + sigma**2 * np.eye(ok.sum())
            gain = p @ h.T @ np.linalg.inv(s)
            x = x + gain @ (y[ok] - h @ x)
            p = (np.eye(6) - gain @ h) @ p
        est.update(TrackerSample(t_s=k * PERIOD_S, arrival_s=(k + 1) * PERIOD_S, y=y))
        np.testing.assert_allclose(est.state, x, rtol=0, atol=1e-6)
        np.testing.assert_allclose(est.covariance, p, rtol=1e-6, atol=1e-12)
        # The prediction one period ahead keeps the mean (random walk).
        np.testing.assert_allclose(est.predict((k + 1) * PERIOD_S).translation_mm, x[3:], atol=1e-6)
    assert np.allclose(est.reference_rotation, np.eye(3))


def test_predict_does_not_disturb_the_filter():
    setup, samples = simulate_tracking(Turn(), TrackerConfig(), 0.6, np.random.default_rng(1))
    a, b = UkfEstimator(recentre_deg=2.0), UkfEstimator(recentre_deg=2.0)
    a.reset(setup)
    b.reset(setup)
    for s in samples:
        a.update(s)
        b.update(s)
        for h in (0.5, 1.0, 3.0, 40.0):
            b.predict(s.t_s + h * PERIOD_S)
    assert np.array_equal(a.state, b.state) and np.array_equal(a.covariance, b.covariance)
    assert np.array_equal(a.reference_rotation, b.reference_rotation)


def test_predict_covariance_grows_by_nu_per_period():
    # The filter's own predict step: after h periods the covariance is P + h nu I.
    setup, samples = simulate_tracking(Still(), TrackerConfig(), 0.1, np.random.default_rng(2))
    est = UkfEstimator(nu=1e-5)
    est.reset(setup)
    for s in samples:
        est.update(s)
    p = est.covariance
    est._advance(2.5 * PERIOD_S)
    np.testing.assert_allclose(est.covariance, p + 2.5e-5 * np.eye(6), rtol=1e-9, atol=1e-15)


def test_left_jacobian_matches_finite_differences_of_rotations():
    w = np.array([0.3, -0.2, 0.25])
    base = Rotation.from_rotvec(w)
    eps = 1e-6
    jac = np.empty((3, 3))
    for i in range(3):
        dw = np.zeros(3)
        dw[i] = eps
        plus = (Rotation.from_rotvec(w + dw) * base.inv()).as_rotvec()
        minus = (Rotation.from_rotvec(w - dw) * base.inv()).as_rotvec()
        jac[:, i] = (plus - minus) / (2 * eps)
    np.testing.assert_allclose(so3_left_jacobian(w), jac, atol=1e-8)


def test_nees_is_chi_square_on_truth_drawn_from_the_model():
    n_runs, n_steps, nu_rot, nu_tr = 40, 100, 1e-5, 1e-3
    cfg = TrackerConfig(reference="geometry")  # the model's noise, nothing else
    checks = (50, 99)
    nees = np.zeros((n_runs, len(checks)))
    n_recentred = 0
    for run_i in range(n_runs):
        rng = np.random.default_rng(100 + run_i)
        truth = RandomWalk(n_steps, nu_rot, nu_tr, rng)
        setup, samples = simulate_tracking(truth, cfg, (n_steps - 1) * PERIOD_S, rng)
        est = UkfEstimator(nu_rotation_rad2=nu_rot, nu_translation_mm2=nu_tr, recentre_deg=0.3)
        est.reset(setup)
        j = 0
        for k, s in enumerate(samples):
            est.update(s)
            if k in checks:
                # Error in the filter's own chart: truth as R = expm(S(w)) R_ref.
                w_true = Rotation.from_matrix(truth.rot[k] @ est.reference_rotation.T).as_rotvec()
                err = np.concatenate([w_true, truth.d[k]]) - est.state
                nees[run_i, j] = err @ np.linalg.solve(est.covariance, err)
                j += 1
        n_recentred += not np.allclose(est.reference_rotation, np.eye(3))
    assert n_recentred > n_runs // 2  # the transport of the covariance is exercised
    lo, hi = chi2.ppf([0.025, 0.975], 6 * n_runs) / n_runs
    for j in range(len(checks)):
        assert lo < nees[:, j].mean() < hi, (nees.mean(axis=0), lo, hi)


def test_missing_rows_long_dropouts_and_empty_samples_give_valid_poses():
    cfg = TrackerConfig(dropout_probability=0.3)
    setup, samples = simulate_tracking(Turn(), cfg, 1.5, np.random.default_rng(3))
    nan = np.full_like(samples[0].y, np.nan)
    for k in list(range(60, 160)) + [200]:  # a 0.5 s dropout and one empty sample
        samples[k] = TrackerSample(samples[k].t_s, samples[k].arrival_s, nan)
    for k in range(220, 240):  # only the vectors (rotation only)
        y = samples[k].y.copy()
        y[:12] = np.nan
        samples[k] = TrackerSample(samples[k].t_s, samples[k].arrival_s, y)
    for nu in (1e-10, 1e-4, 1.0):
        poses = run(UkfEstimator(nu=nu), setup, samples)
        assert_valid_rotations(poses)
    # A filter whose every sample is empty predicts the reference pose.
    empty = [TrackerSample(s.t_s, s.arrival_s, nan) for s in samples[:20]]
    poses = run(UkfEstimator(), setup, empty)
    assert all(
        np.allclose(p.rotation, np.eye(3)) and np.allclose(p.translation_mm, 0) for p in poses
    )


def ml_rigid_fit(y, setup, x0=None):
    """Maximum-likelihood rigid pose ``[rotvec; d]`` of one observation (scipy least squares)."""
    b, sig = setup.observation_matrix, setup.noise_sigma
    ok = np.isfinite(y)

    def res(x):
        rot = Rotation.from_rotvec(x[:3]).as_matrix()
        return ((b @ np.concatenate([rot.reshape(9, order="F"), x[3:]]) - y) / sig)[ok]

    x0 = np.zeros(6) if x0 is None else x0
    return least_squares(res, x0, xtol=1e-12, ftol=1e-12, gtol=1e-12).x


def pose_params(pose):
    """``[rotvec (rad); d (mm)]`` of a pose."""
    return np.concatenate([Rotation.from_matrix(pose.rotation).as_rotvec(), pose.translation_mm])


def static_params(setup, samples):
    b, wts = setup.observation_matrix, 1.0 / setup.noise_sigma
    return np.array([pose_params(static_fit(s.y, b, weights=wts)) for s in samples])


@pytest.mark.parametrize("reference", ["first_measurement", "geometry"])
def test_tiny_nu_on_still_converges_to_the_measured_pose(reference):
    # nu = 1e-10: the filter becomes the batch fit of a constant pose, i.e. the
    # rigid ML fit of the mean measurement. With the known geometry as the
    # reference this is also the mean of the static fits (both estimate the
    # identity); with the noisy first measurement as the reference the two
    # differ by how the 12-parameter linear fit and the rigid fit absorb the
    # reference's noise, so only the rigid fit is compared there.
    cfg = TrackerConfig(reference=reference)
    setup, samples = simulate_tracking(Still(), cfg, 2.0, np.random.default_rng(4))
    spread = static_params(setup, samples).std(axis=0)
    final = pose_params(run(UkfEstimator(nu=1e-10), setup, samples)[-1])
    measured = ml_rigid_fit(np.mean([s.y for s in samples], axis=0), setup)
    # Translation: memory far longer than the run (a batch fit); rotation, whose
    # per-sample variance is ~1e-6 rad^2, remembers ~sqrt(1e-6 / 1e-10) = 100 samples.
    assert np.all(np.abs(final - measured) < np.array([0.2] * 3 + [0.02] * 3) * spread)
    if reference == "geometry":
        mean_static = static_params(setup, samples).mean(axis=0)
        assert np.all(np.abs(final - mean_static) < 0.15 * spread)


def test_large_nu_follows_the_noise():
    # With nu = 1 the prior is forgotten at every sample, and the jitter is close
    # to the static fit's. For the rotation and the in-plane translation each
    # estimate is the per-sample rigid ML fit; along z (the markers' long axis)
    # the unscented transform's second-order mean for a 1 rad prior spread
    # makes it noisier than that fit (as noisy as the static fit).
    cfg = TrackerConfig(reference="geometry")
    setup, samples = simulate_tracking(Still(), cfg, 0.5, np.random.default_rng(5))
    est = UkfEstimator(nu=1.0)
    est.reset(setup)
    ukf_x, ml_x = [], []
    for s in samples:
        est.update(s)
        ukf_x.append(pose_params(est.predict(s.t_s)))
        ml_x.append(ml_rigid_fit(s.y, setup, ukf_x[-1]))
    ukf_x, ml_x = np.array(ukf_x)[10:], np.array(ml_x)[10:]
    static_x = static_params(setup, samples)[10:]
    assert np.all(np.abs(ukf_x - ml_x).max(axis=0)[:5] < 0.1 * ml_x.std(axis=0)[:5])
    ratio = ukf_x.std(axis=0) / static_x.std(axis=0)
    assert np.all((ratio > 0.5) & (ratio < 1.15)), ratio
    smooth = np.array([pose_params(p) for p in run(UkfEstimator(nu=1e-9), setup, samples, 0)])
    assert np.all(smooth[50:].std(axis=0) < 0.4 * ukf_x.std(axis=0))


@pytest.mark.parametrize("recentre_deg", [10.0, None])
def test_twenty_degree_turn_stays_a_rotation_and_is_tracked(recentre_deg):
    setup, samples = simulate_tracking(Turn(), TrackerConfig(), 1.0, np.random.default_rng(6))
    est = UkfEstimator(recentre_deg=recentre_deg)
    poses = run(est, setup, samples)
    assert_valid_rotations(poses)
    rot, d = Turn().rotations_translations(np.array([samples[-1].t_s + PERIOD_S]))
    assert rotation_angle_deg(poses[-1].rotation, rot[0]) < 0.3
    assert np.linalg.norm(poses[-1].translation_mm - d[0]) < 0.3
    assert np.allclose(est.reference_rotation, np.eye(3)) == (recentre_deg is None)


def test_recentring_changes_the_estimate_only_to_second_order():
    setup, samples = simulate_tracking(Turn(), TrackerConfig(), 1.0, np.random.default_rng(7))
    every = run(UkfEstimator(recentre_deg=0.0), setup, samples)
    never = run(UkfEstimator(recentre_deg=None), setup, samples)
    diff_deg = [
        rotation_angle_deg(a.rotation, b.rotation) for a, b in zip(every, never, strict=True)
    ]
    diff_mm = [
        np.linalg.norm(a.translation_mm - b.translation_mm)
        for a, b in zip(every, never, strict=True)
    ]
    assert max(diff_deg) < 0.02 and max(diff_mm) < 0.02
