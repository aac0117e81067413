"""The non-causal smooth step: the Kalman filters' RTS smoothers against filterpy's own,
the generic local fit and pose interpolation against hand computations, the Hankel
centred windows against the truth."""

from functools import partial

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter
from scipy.spatial.transform import Rotation

from mrisim.estimators.feed import track
from mrisim.estimators.filters.kalman_cv import (
    KalmanCvEstimator,
    cv_process_noise,
    cv_transition,
    static_fit_pose_covariance,
)
from mrisim.estimators.filters.smoother import _to_chart
from mrisim.estimators.filters.ukf import UkfEstimator, _observe
from mrisim.estimators.hankel.estimator import HankelEstimator
from mrisim.estimators.rigid_fit import rigid_fit
from mrisim.estimators.smoothing import interpolate_poses, smooth_static_fits
from mrisim.estimators.static import least_squares_state
from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import project_to_so3, recentre_transform, so3_left_jacobian_inverse
from mrisim.motion.components import NodMotion
from mrisim.motion.model import build_motion
from mrisim.run.metrics import pose_errors
from mrisim.testing import generated_tracker_data
from mrisim.tracker.model import TrackerConfig, simulate_tracking


@pytest.fixture(scope="module")
def data():
    return generated_tracker_data(dropout_probability=0.05, seed=4)


def _times(data):
    return np.array([s.t_s for s in data.samples])


def _max_pose_difference(poses, rotations, translations):
    deg = max(
        np.degrees(np.linalg.norm(Rotation.from_matrix(p.rotation.T @ r).as_rotvec()))
        for p, r in zip(poses, rotations, strict=True)
    )
    mm = max(np.linalg.norm(p.translation_mm - d) for p, d in zip(poses, translations, strict=True))
    return deg, mm


def test_kalman_cv_smoother_is_filterpys_rts(data):
    est = KalmanCvEstimator(recentre_deg=None)
    setup = data.setup
    b, sigma = setup.observation_matrix, setup.noise_sigma
    kf = KalmanFilter(dim_x=12, dim_z=6)
    kf.x = np.zeros(12)
    kf.P = est._p_init.copy()
    kf.H = np.hstack([np.eye(6), np.zeros((6, 6))])
    zs, rs, fs, qs = [], [], [], []
    t_prev = None
    for sample in data.samples:
        dt = 0.0 if t_prev is None else sample.t_s - t_prev
        t_prev = sample.t_s
        fs.append(cv_transition(dt))
        qs.append(cv_process_noise(dt, est._psd))
        # kalman_cv's measurement: the 12-parameter fit of a complete sample, the
        # rigid fit (with its own covariance) of one with missing entries
        if np.isfinite(sample.y).all():
            x12 = least_squares_state(sample.y, b, weights=1 / sigma)
            r_fit = project_to_so3(x12[:9].reshape(3, 3, order="F"))
            d_fit = x12[9:]
            cov = static_fit_pose_covariance(r_fit, b, sigma, np.isfinite(sample.y))
        else:
            fit = rigid_fit(sample.y, setup.points_mm, setup.vectors, sigma)
            if fit is None:
                zs.append(None)
                rs.append(np.eye(6))
                continue
            r_fit, d_fit, cov = fit.pose.rotation, fit.pose.translation_mm, fit.covariance
        w = Rotation.from_matrix(r_fit).as_rotvec()
        jinv = np.eye(6)
        jinv[:3, :3] = so3_left_jacobian_inverse(w)
        zs.append(np.concatenate([w, d_fit]))
        rs.append(jinv @ cov @ jinv.T)
    means, covs, _, _ = kf.batch_filter(zs, Fs=fs, Qs=qs, Rs=rs)
    smoothed, _, _, _ = kf.rts_smoother(means, covs, Fs=fs, Qs=qs)
    rot = Rotation.from_rotvec(smoothed[:, :3]).as_matrix()
    poses = est.smooth(setup, data.samples, _times(data))
    deg, mm = _max_pose_difference(poses, rot, smoothed[:, 3:6])
    assert deg < 1e-9 and mm < 1e-9


def test_ukf_smoother_is_filterpys_unscented_rts(data):
    est = UkfEstimator(recentre_deg=None)
    setup = data.setup
    p = est.params
    b, sigma = setup.observation_matrix, setup.noise_sigma
    points = MerweScaledSigmaPoints(6, alpha=p.alpha, beta=p.beta, kappa=p.kappa)
    ukf = UnscentedKalmanFilter(
        dim_x=6, dim_z=b.shape[0], dt=setup.period_s, hx=None, fx=lambda x, dt: x, points=points
    )
    ukf.x = np.zeros(6)
    ukf.P = est._p_init.copy()
    q = np.diag(p.nu_per_axis)
    xs, ps = [], []
    for k, sample in enumerate(data.samples):
        ukf.Q = np.zeros((6, 6)) if k == 0 else q  # the first sample does not advance time
        ukf.predict()
        ok = np.isfinite(sample.y)
        if ok.any():
            hx = partial(_observe, b_rot=b[ok, :9], b_trans=b[ok, 9:], r_ref=np.eye(3))
            ukf.update(sample.y[ok], R=np.diag(sigma[ok] ** 2), hx=hx)
        xs.append(ukf.x.copy())
        ps.append(ukf.P.copy())
    ukf.Q = q
    smoothed, _, _ = ukf.rts_smoother(np.array(xs), np.array(ps))
    rot = Rotation.from_rotvec(smoothed[:, :3]).as_matrix()
    poses = est.smooth(setup, data.samples, _times(data))
    deg, mm = _max_pose_difference(poses, rot, smoothed[:, 3:6])
    assert deg < 1e-8 and mm < 1e-8


def test_chart_change_undoes_the_recentring():
    # Re-centring from the chart of r_old to r_new = expm(S(w0)) r_old maps the rates by
    # J_l(w0) (recentre_transform); taking a state back must undo that, and keep the rotation.
    rng = np.random.default_rng(3)
    x = rng.normal(size=12) * 0.1
    r_old = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix()
    w0 = np.array([0.2, 0.1, -0.1])
    r_new = Rotation.from_rotvec(w0).as_matrix() @ r_old
    x_new = recentre_transform(w0, 12, (0, 6)) @ x
    x_new[:3] = Rotation.from_matrix(
        Rotation.from_rotvec(x[:3]).as_matrix() @ r_old @ r_new.T
    ).as_rotvec()
    np.testing.assert_allclose(_to_chart(x_new, r_new, r_old, (0, 6)), x, atol=1e-12)
    np.testing.assert_array_equal(_to_chart(x, r_old, r_old, (0, 6)), x)


@pytest.mark.parametrize(
    ("cls", "params"), [(KalmanCvEstimator, {}), (UkfEstimator, {"nu_rotation_rad2": 1e-8})]
)
def test_rts_with_recentring_agrees_and_beats_the_filter(cls, params):
    # A 20-degree turn: the chart re-centres every update with recentre_deg = 0.
    rng = np.random.default_rng(7)
    motion = build_motion(
        [NodMotion(axis=(0.2, 0.1, 1.0), amplitude_deg=20.0, onset_s=0.1, duration_s=0.8)],
        duration_s=1.0,
        rng=rng,
    )
    setup, samples = simulate_tracking(
        motion, TrackerConfig(sigma_points_mm=0.1, sigma_vectors=0.01), 1.0, rng
    )
    times = np.array([s.t_s for s in samples])
    rot, d = motion.rotations_translations(times)
    every = cls(recentre_deg=0.0, **params).smooth(setup, samples, times)
    never = cls(recentre_deg=None, **params).smooth(setup, samples, times)
    deg, mm = _max_pose_difference(
        every, [p.rotation for p in never], [p.translation_mm for p in never]
    )
    assert deg < 0.05 and mm < 0.05
    r_f, d_f, _ = track(cls(recentre_deg=0.0, **params), setup, samples, times + setup.latency_s)
    smoothed = pose_errors(
        np.array([p.rotation for p in every]), np.array([p.translation_mm for p in every]), rot, d
    )
    causal = pose_errors(r_f, d_f, *motion.rotations_translations(times + setup.latency_s))
    assert smoothed[0].mean() < 0.8 * causal[0].mean()
    assert smoothed[1].mean() < 0.8 * causal[1].mean()


def test_generic_smoother_is_exact_without_noise_and_reproduces_quadratics():
    rng = np.random.default_rng(0)
    # translation only, quadratic in time: a local quadratic fit reproduces it exactly
    from mrisim.motion.components import DriftMotion

    motion = build_motion([DriftMotion(rate_mm_per_s=(1.0, -2.0, 0.5))], duration_s=0.5, rng=rng)
    setup, samples = simulate_tracking(
        motion,
        TrackerConfig(sigma_points_mm=0.0, sigma_vectors=0.0, reference="geometry"),
        0.5,
        rng,
    )
    times = np.array([s.t_s for s in samples])
    _, d = motion.rotations_translations(times)
    for half in (0.0, 0.03):
        poses = smooth_static_fits(setup, samples, times, half_window_s=half)
        err = max(np.linalg.norm(p.translation_mm - t) for p, t in zip(poses, d, strict=True))
        assert err < 1e-9
    # between samples, and a nod: exact at the samples with a zero window
    nod = build_motion(
        [NodMotion(axis="z", amplitude_deg=5.0, onset_s=0.1, duration_s=0.3)],
        duration_s=0.5,
        rng=rng,
    )
    setup, samples = simulate_tracking(
        nod, TrackerConfig(sigma_points_mm=0.0, sigma_vectors=0.0, reference="geometry"), 0.5, rng
    )
    times = np.array([s.t_s for s in samples])
    rot, _ = nod.rotations_translations(times)
    poses = smooth_static_fits(setup, samples, times, half_window_s=0.0)
    assert (
        max(
            np.degrees(np.linalg.norm(Rotation.from_matrix(p.rotation.T @ r).as_rotvec()))
            for p, r in zip(poses, rot, strict=True)
        )
        < 1e-9
    )


def test_generic_smoother_averages_the_noise(data):
    times = _times(data)
    rot, d = data.motion.rotations_translations(times)
    fits = smooth_static_fits(data.setup, data.samples, times, half_window_s=0.0)
    smooth = smooth_static_fits(data.setup, data.samples, times, half_window_s=0.05)

    def err(poses):
        return pose_errors(
            np.array([p.rotation for p in poses]),
            np.array([p.translation_mm for p in poses]),
            rot,
            d,
        )

    assert err(smooth)[0].mean() < 0.8 * err(fits)[0].mean()
    # (the translation error is dominated by the noisy reference P0, the first sample)


def test_interpolate_poses_against_hand_values():
    r0 = Rotation.from_euler("z", 0.0).as_matrix()
    r1 = Rotation.from_euler("z", 10.0, degrees=True).as_matrix()
    poses = interpolate_poses(
        [0.0, 1.0], [r0, r1], [[0, 0, 0], [2.0, 4.0, 0]], [-1.0, 0.0, 0.25, 1.0, 3.0]
    )
    angles = [np.degrees(Rotation.from_matrix(p.rotation).as_rotvec()[2]) for p in poses]
    np.testing.assert_allclose(angles, [0.0, 0.0, 2.5, 10.0, 10.0], atol=1e-12)
    np.testing.assert_allclose(poses[2].translation_mm, [0.5, 1.0, 0.0])
    np.testing.assert_array_equal(poses[3].rotation, r1)  # a knot's own pose, bit for bit


def test_hankel_centred_windows_beat_its_prediction(data):
    times = _times(data)
    rot, d = data.motion.rotations_translations(times)
    est = HankelEstimator(window=10)
    poses = est.smooth(data.setup, data.samples, times)
    assert len(poses) == times.size and all(isinstance(p, Pose) for p in poses)
    smoothed = pose_errors(
        np.array([p.rotation for p in poses]), np.array([p.translation_mm for p in poses]), rot, d
    )
    later = times + data.setup.latency_s
    r_c, d_c, _ = track(HankelEstimator(window=10), data.setup, data.samples, later)
    causal = pose_errors(r_c, d_c, *data.motion.rotations_translations(later))
    assert smoothed[0].mean() < causal[0].mean()
