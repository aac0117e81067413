"""The IMM estimator against a hand-written IMM (Blom and Bar-Shalom's equations)."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.linalg import expm

from mrisim.estimators import build_estimator
from mrisim.estimators.filters.imm import ImmEstimator, still_noise_scale
from mrisim.estimators.filters.params import ImmParams
from mrisim.motion.components import NodMotion, StepMotion
from mrisim.motion.model import build_motion
from mrisim.testing import check_estimator
from mrisim.tracker.model import TrackerConfig, simulate_tracking
from mrisim.tracker.samples import (
    TrackerSample,
    TrackerSetup,
    default_points_mm,
    default_vectors,
)


def _samples(n: int, *, seed: int = 0, amplitude_deg: float = 0.5):
    motion = build_motion(
        [
            NodMotion(
                axis="x",
                onset_s=0.1,
                duration_s=0.3,
                amplitude_deg=amplitude_deg,
                translation_mm=(0.0, 0.5, 0.2),
            )
        ],
        duration_s=n * 0.005,
        rng=np.random.default_rng(seed),
    )
    config = TrackerConfig(period_s=0.005, latency_s=0.005)
    return simulate_tracking(motion, config, n * 0.005, np.random.default_rng(seed + 1))


def _hand_imm(zs, rs, dt, p: ImmParams):
    """Two-model IMM (still, cv) written from the textbook equations, no filterpy."""
    n = 12
    i6 = np.eye(6)
    f_still = np.zeros((n, n))
    f_still[:6, :6] = i6
    f_cv = np.eye(n)
    f_cv[:6, 6:] = dt * i6
    qs = np.array([p.still_psd_rotation_rad2_s] * 3 + [p.still_psd_translation_mm2_s] * 3)
    qa = np.array([p.accel_psd_rotation_rad2_s3] * 3 + [p.accel_psd_translation_mm2_s3] * 3)
    q_still = np.zeros((n, n))
    q_still[:6, :6] = np.diag(qs * dt)
    q_cv = np.block(
        [
            [np.diag(qa * dt**3 / 3), np.diag(qa * dt**2 / 2)],
            [np.diag(qa * dt**2 / 2), np.diag(qa * dt)],
        ]
    )
    a, b = 1.0 / p.still_dwell_s, 1.0 / p.moving_dwell_s
    m = expm(np.array([[-a, a], [b, -b]]) * dt)
    fs, qs_ = [f_still, f_cv], [q_still, q_cv]
    h = np.hstack([i6, np.zeros((6, 6))])
    p0 = np.diag(
        np.repeat(
            [
                p.initial_rotation_var_rad2,
                p.initial_translation_var_mm2,
                p.initial_rotation_rate_var_rad2_s2,
                p.initial_translation_rate_var_mm2_s2,
            ],
            3,
        )
    )
    xs = [np.zeros(n), np.zeros(n)]
    ps = [p0.copy(), p0.copy()]
    mu = np.array([p.initial_still_probability, 1 - p.initial_still_probability])
    for k, (z, r) in enumerate(zip(zs, rs, strict=True)):
        if k > 0:
            cbar = mu @ m
            w = m * mu[:, None] / cbar[None, :]
            new_x, new_p = [], []
            for j in range(2):
                x0 = w[0, j] * xs[0] + w[1, j] * xs[1]
                p0j = sum(w[i, j] * (ps[i] + np.outer(xs[i] - x0, xs[i] - x0)) for i in range(2))
                new_x.append(fs[j] @ x0)
                new_p.append(fs[j] @ p0j @ fs[j].T + qs_[j])
            xs, ps = new_x, new_p
        else:
            cbar = mu @ m
        like = np.empty(2)
        for j in range(2):
            s = h @ ps[j] @ h.T + r
            v = z - h @ xs[j]
            k_gain = ps[j] @ h.T @ np.linalg.inv(s)
            like[j] = np.exp(-0.5 * v @ np.linalg.solve(s, v)) / np.sqrt(
                np.linalg.det(2 * np.pi * s)
            )
            xs[j] = xs[j] + k_gain @ v
            i_kh = np.eye(n) - k_gain @ h
            ps[j] = i_kh @ ps[j] @ i_kh.T + k_gain @ r @ k_gain.T
        mu = cbar * like
        mu = mu / mu.sum()
    return mu[0] * xs[0] + mu[1] * xs[1], mu


def test_imm_matches_hand_written_imm() -> None:
    setup, samples = _samples(60)
    # the hand-written IMM takes the densities as given (the scaling has its own test)
    params = ImmParams(recentre_deg=None, still_psd_scaling="absolute")
    est = ImmEstimator(params)
    est.reset(setup)
    ref = ImmEstimator(params)  # only its measurement function (the static fit) is used
    ref.reset(setup)
    zs, rs = [], []
    for s in samples:
        est.update(s)
        z, r = ref._measure(np.asarray(s.y))
        zs.append(z)
        rs.append(r)
    x_hand, mu_hand = _hand_imm(zs, rs, 0.005, params)
    np.testing.assert_allclose(est.mode_probabilities, mu_hand, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(est.state, x_hand, rtol=1e-6, atol=1e-9)


def test_mode_probabilities_follow_the_motion() -> None:
    setup, samples = _samples(120, amplitude_deg=3.0)
    est = ImmEstimator()
    est.reset(setup)
    still, moving = [], []
    for k, s in enumerate(samples):
        est.update(s)
        (still if k < 20 else moving if 30 <= k < 70 else []).append(est.mode_probabilities[0])
    assert np.mean(still) > 0.8
    assert np.mean(moving) < np.mean(still)


def test_a_jump_moves_the_probability_to_the_moving_model() -> None:
    """A 5 mm jump (50 sigma): every model's likelihood underflows, and filterpy
    clamps each to the same smallest float; in the log domain the moving model,
    whose velocity prior is wider, is far likelier than the still one."""
    motion = build_motion(
        [StepMotion(onset_s=0.2, ramp_s=0.0, translation_mm=(5.0, 0.0, 0.0))],
        duration_s=0.3,
        rng=np.random.default_rng(0),
    )
    config = TrackerConfig(period_s=0.005)
    setup, samples = simulate_tracking(motion, config, 0.3, np.random.default_rng(1))
    est = ImmEstimator()
    est.reset(setup)
    jump = next(k for k, s in enumerate(samples) if s.t_s >= 0.2)
    for s in samples[:jump]:
        est.update(s)
    assert est.mode_probabilities[0] > 0.9  # a still head
    est.update(samples[jump])
    assert est.mode_probabilities[0] < 1e-3


def test_mode_transition_is_a_markov_chain_in_seconds() -> None:
    est = ImmEstimator(still_dwell_s=4.0, moving_dwell_s=0.5)
    m1 = est.mode_transition(0.01)
    np.testing.assert_allclose(m1.sum(axis=1), 1.0)
    np.testing.assert_allclose(est.mode_transition(0.02), m1 @ m1, atol=1e-12)
    a, b = 1 / 4.0, 1 / 0.5  # closed form of the two-state chain
    assert m1[0, 1] == pytest.approx(a / (a + b) * (1 - np.exp(-(a + b) * 0.01)), rel=1e-9)


@pytest.mark.parametrize("models", [["still", "cv"], ["still", "cv", "ca"]])
def test_imm_passes_check_estimator(models: list[str]) -> None:
    check_estimator(ImmEstimator, params={"models": models})


@pytest.mark.parametrize("models", [["cv", "ca"], ["still", "still", "cv"], ["still"]])
def test_bad_model_lists_are_refused(models: list[str]) -> None:
    with pytest.raises(ValidationError):
        ImmParams(models=models)


def _precise_setup(scale: float = 1.0) -> TrackerSetup:
    """One point and three axes (the optical preset's geometry) with a precise tracker."""
    sigma = scale * np.concatenate([[0.01, 0.01, 0.03], np.full(9, 1.75e-4)])
    return TrackerSetup(
        np.array([[0.0], [95.0], [40.0]]), np.eye(3), 0.01, 1.75e-4, 0.0125, 0.0125, row_sigma=sigma
    )


def test_still_noise_scale_by_hand() -> None:
    paper = TrackerSetup(default_points_mm(), default_vectors(), 0.1, 0.01, 0.005, 0.005)
    assert np.array_equal(still_noise_scale(paper), [1.0, 1.0])  # exactly: results unchanged
    # every sigma 3x the paper's: every variance of the linear fit 9x
    three = TrackerSetup(default_points_mm(), default_vectors(), 0.3, 0.03, 0.005, 0.005)
    np.testing.assert_allclose(still_noise_scale(three), [9.0, 9.0], rtol=1e-9)


def test_imm_on_a_still_head_with_a_precise_tracker() -> None:
    """Scaled with the noise, the still model averages as long as for the paper's tracker."""
    setup = _precise_setup()
    rng = np.random.default_rng(3)
    y0 = setup.observation_matrix @ np.concatenate([np.eye(3).reshape(9, order="F"), np.zeros(3)])
    samples = [
        TrackerSample(k * 0.0125, k * 0.0125, y0 + rng.normal(size=12) * setup.noise_sigma)
        for k in range(160)
    ]
    errors = {}
    for scaling in ("noise", "absolute"):
        est = build_estimator("imm", {"still_psd_scaling": scaling})
        est.reset(setup)
        rot, tr = [], []
        for k, s in enumerate(samples):
            est.update(s)
            if k >= 40:
                pose = est.predict(s.t_s + 0.0125)
                rot.append(np.degrees(np.linalg.norm(pose.rotation - np.eye(3)) / np.sqrt(2)))
                tr.append(np.linalg.norm(pose.translation_mm))
        errors[scaling] = (np.mean(rot), np.mean(tr))
    assert errors["noise"][0] < 0.75 * errors["absolute"][0], errors
    assert errors["noise"][1] < 0.75 * errors["absolute"][1], errors
