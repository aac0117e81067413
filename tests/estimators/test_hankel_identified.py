"""The Ho-Kalman realisation against exact linear systems; the identified predictor's contract."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mrisim.estimators.hankel.estimator import HankelEstimator
from mrisim.estimators.hankel.identified import HankelKalmanEstimator, _stabilised, ho_kalman
from mrisim.testing import check_estimator
from mrisim.tracker.samples import TrackerSample, TrackerSetup, observation_matrix


def _lti_trajectory(n_t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A constant, a ramp and a damped oscillation seen through 4 outputs."""
    th = 0.2
    a = np.zeros((4, 4))
    a[:2, :2] = [[1.0, 1.0], [0.0, 1.0]]  # constant + ramp (double integrator)
    a[2:, 2:] = 0.97 * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    rng = np.random.default_rng(4)
    c = rng.normal(size=(4, 4))
    z0 = np.array([1.0, 0.05, 0.3, -0.2])
    x = np.stack([c @ np.linalg.matrix_power(a, k) @ z0 for k in range(n_t)], axis=1)
    return a, c, x


def test_ho_kalman_recovers_the_system_and_its_continuation() -> None:
    a, _, x = _lti_trajectory(60)
    model = ho_kalman(x[:, :31], block_rows=15, max_order=4, order_tol=1e-8)
    assert model is not None and model.order == 4
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(model.a)),
        np.sort_complex(np.linalg.eigvals(a)),
        atol=1e-6,
    )
    z = model.states[:, 0]
    predicted = np.stack([model.c @ np.linalg.matrix_power(model.a, k) @ z for k in range(60)], 1)
    np.testing.assert_allclose(predicted, x, atol=1e-6 * np.abs(x).max())


def test_order_follows_the_singular_values() -> None:
    _, _, x = _lti_trajectory(31)
    assert ho_kalman(x, block_rows=15, max_order=2, order_tol=1e-8).order == 2
    const = np.ones((3, 31))
    assert ho_kalman(const, block_rows=15, max_order=4, order_tol=1e-8).order == 1


def test_growing_modes_are_pulled_onto_the_unit_circle() -> None:
    a = np.diag([1.2, 0.5])
    lam = np.linalg.eigvals(_stabilised(a))
    np.testing.assert_allclose(sorted(np.abs(lam)), [0.5, 1.0])
    stable = np.diag([0.9, 0.5])
    assert _stabilised(stable) is stable
    # a constant mode beside a growing one keeps its eigenvalue one
    rng = np.random.default_rng(3)
    basis = rng.normal(size=(3, 3))
    mixed = basis @ np.diag([1.0, 1.15, 0.5]) @ np.linalg.inv(basis)
    lam = np.sort(np.abs(np.linalg.eigvals(_stabilised(mixed))))
    np.testing.assert_allclose(lam, [0.5, 1.0, 1.0], atol=1e-9)
    # a growing complex pair is scaled onto the circle, its angle kept
    th = 0.3
    rot = 1.1 * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    lam = np.linalg.eigvals(_stabilised(rot))
    np.testing.assert_allclose(np.abs(lam), [1.0, 1.0])
    np.testing.assert_allclose(np.sort(np.abs(np.angle(lam))), [th, th])


def test_noisy_ramp_keeps_its_velocity() -> None:
    """A constant plus a ramp seen through 12 outputs with noise 1e-5: the realised
    order-2 model continues the ramp (10 steps past the window) to about the
    noise, whether or not noise made it slightly unstable."""
    rng = np.random.default_rng(7)
    errors, unstable = [], 0
    for _ in range(40):
        c = rng.normal(size=(12, 2))
        k = np.arange(41)
        truth = c @ np.stack([np.ones_like(k, dtype=float), 0.1 * k])
        x = truth[:, :31] + 1e-5 * rng.normal(size=(12, 31))
        model = ho_kalman(x, block_rows=15, max_order=2, order_tol=1e-8)
        # a spectral radius of exactly one: the realisation was unstable and scaled
        unstable += abs(np.max(np.abs(np.linalg.eigvals(model.a))) - 1.0) < 1e-12
        z = model.states[:, 0]
        ahead = model.c @ np.linalg.matrix_power(model.a, 40) @ z
        errors.append(
            np.abs(ahead - truth[:, 40]).max() / np.abs(truth[:, 40] - truth[:, 30]).max()
        )
    assert unstable > 0  # the case the stabilisation is for occurs
    assert np.median(errors) < 0.01


def test_hankel_kalman_passes_check_estimator() -> None:
    check_estimator(HankelKalmanEstimator, params={"window": 10})


# -- fast motion with a precise tracker (the optical-marker geometry) ---------------------

_PERIOD_S = 0.0125  # 80 Hz
_ROW_SIGMA = np.concatenate([[0.01, 0.01, 0.03], np.full(9, 1.75e-4)])  # one point, 3 axes


def _fast_nods(t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Raised-cosine nods of 2-3 deg in 0.35-0.5 s with mm shifts: rotations and translations."""
    rv, d = np.zeros((t_s.size, 3)), np.zeros((t_s.size, 3))
    for onset, dur, axis, amp, shift in [
        (0.6, 0.4, [1, 0, 0], 3.0, [0, 1.5, 0.8]),
        (1.3, 0.5, [0, 0, 1], -2.0, [1.0, 0.5, 0]),
    ]:
        u = t_s - onset
        s = np.where((u >= 0) & (u <= dur), 0.5 * (1 - np.cos(2 * np.pi * u / dur)), 0.0)
        rv += np.radians(amp) * s[:, None] * np.array(axis, float)
        d += s[:, None] * np.array(shift, float)
    return Rotation.from_rotvec(rv).as_matrix(), d


def _optical_data(duration_s: float, seed: int = 0):
    p0, v0 = np.array([[0.0], [95.0], [40.0]]), np.eye(3)
    setup = TrackerSetup(p0, v0, 0.01, 1.75e-4, _PERIOD_S, _PERIOD_S, row_sigma=_ROW_SIGMA)
    t = np.arange(0.0, duration_s, _PERIOD_S)
    rot, d = _fast_nods(t)
    b = observation_matrix(p0, v0)
    rng = np.random.default_rng(seed)
    samples = [
        TrackerSample(
            t[k],
            t[k],
            b @ np.concatenate([rot[k].reshape(9, order="F"), d[k]])
            + rng.normal(size=12) * _ROW_SIGMA,
        )
        for k in range(t.size)
    ]
    return setup, samples


def _mean_errors(estimator, setup, samples, horizons, warm_s=0.5):
    """Mean rotation (deg) and translation (mm) errors ``h`` periods past each sample."""
    estimator.reset(setup)
    errors = {h: ([], []) for h in horizons}
    for s in samples:
        estimator.update(s)
        if s.t_s < warm_s:
            continue
        for h in horizons:
            t = s.t_s + h * _PERIOD_S
            rot, d = _fast_nods(np.array([t]))
            pose = estimator.predict(t)
            rel = Rotation.from_matrix(rot[0].T @ pose.rotation)
            errors[h][0].append(np.degrees(rel.magnitude()))
            errors[h][1].append(np.linalg.norm(pose.translation_mm - d[0]))
    return {h: (np.mean(r), np.mean(t)) for h, (r, t) in errors.items()}


def test_realisation_weights_the_precise_rotation() -> None:
    """The root cause: realised on raw [vec(R); d], the order cut drops the rotation's motion.

    A window of the nod's onset (x exact plus the static fit's noise): the model's one-step
    prediction of the window from its own least-squares states is far off for the raw
    realisation (the old one) and close for the centred, noise-scaled one.
    """
    setup, _ = _optical_data(0.1)
    est = HankelKalmanEstimator()
    est.reset(setup)
    t = np.arange(0.375, 0.76, _PERIOD_S)
    rot, d = _fast_nods(t)
    x = np.vstack([np.array([r.reshape(9, order="F") for r in rot]).T, d.T])
    x = x + np.random.default_rng(1).normal(size=x.shape) * est._parameter_sigma[:, None]

    def one_step_error(model):
        z = np.linalg.lstsq(model.c, x - model.offset[:, None], rcond=None)[0]
        ahead = model.offset[:, None] + model.c @ model.a @ z[:, :-1]
        return np.abs(ahead[:9] - x[:9, 1:]).max()  # rotation entries

    raw = ho_kalman(x, block_rows=15, max_order=3, order_tol=1e-4)
    assert one_step_error(raw) > 0.1  # about 2 on this window: entries of a rotation are <= 1
    assert one_step_error(est._realise(x)) < 0.01


@pytest.mark.slow
def test_fast_motion_with_the_optical_preset_within_1_5_hankel() -> None:
    setup, samples = _optical_data(2.0)
    horizons = (1, 2, 4)
    hk = _mean_errors(HankelKalmanEstimator(), setup, samples, horizons)
    ref = _mean_errors(HankelEstimator(), setup, samples, horizons)
    for h in horizons:
        assert hk[h][0] <= 1.5 * ref[h][0], (h, hk[h], ref[h])
        assert hk[h][1] <= 1.5 * ref[h][1], (h, hk[h], ref[h])
