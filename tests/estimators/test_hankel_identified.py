"""The Ho-Kalman realisation against exact linear systems; the identified predictor's contract."""

from __future__ import annotations

import numpy as np

from mrisim.estimators.hankel.identified import HankelKalmanEstimator, _stabilised, ho_kalman
from mrisim.testing import check_estimator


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
