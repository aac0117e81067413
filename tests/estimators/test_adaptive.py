"""The adaptive filter's covariance matching against hand-computed steps."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mrisim.estimators.filters.adaptive import AdaptiveCvEstimator, matching_estimate
from mrisim.estimators.filters.params import AdaptiveCvParams
from mrisim.motion.components import NodMotion
from mrisim.motion.model import build_motion
from mrisim.testing import check_estimator
from mrisim.tracker.model import TrackerConfig, simulate_tracking


def _samples(n: int, amplitude_deg: float, seed: int = 0):
    motion = build_motion(
        [
            NodMotion(
                axis="x",
                onset_s=0.05,
                duration_s=n * 0.005,
                amplitude_deg=amplitude_deg,
                translation_mm=(0.0, 3.0 * amplitude_deg, 0.0),
            )
        ],
        duration_s=n * 0.005,
        rng=np.random.default_rng(seed),
    )
    config = TrackerConfig(period_s=0.005, latency_s=0.005)
    return simulate_tracking(motion, config, n * 0.005, np.random.default_rng(seed + 1))


def test_matching_estimate_by_hand() -> None:
    v = np.array([1.0, 2.0, 2.0, 0.5, 0.0, 0.0])
    s0 = np.diag([1.0, 1.0, 1.0, 0.1, 0.1, 0.05])
    hq1h = np.diag([0.5, 0.5, 0.5, 2.0, 2.0, 2.0])
    # rotation: (1 + 4 + 4 - 3) / 1.5 = 4; translation: (0.25 - 0.25) / 6 = 0
    np.testing.assert_allclose(matching_estimate(v, s0, hq1h), [4.0, 0.0])


def test_second_update_by_hand() -> None:
    """After two samples the densities are the forgetting average of one matching step."""
    setup, samples = _samples(3, 1.0)
    p = AdaptiveCvParams(adapt_time_s=0.05, match_horizon_s=0.005, recentre_deg=None)
    est = AdaptiveCvEstimator(p)
    est.reset(setup)
    est.update(samples[0])
    x, pcov = est.state, est.covariance
    z, r = est._measure(np.asarray(samples[1].y))
    dt = samples[1].t_s - samples[0].t_s
    f = np.eye(12)
    f[:6, 6:] = dt * np.eye(6)
    q1 = np.block(
        [[np.eye(6) * dt**3 / 3, np.eye(6) * dt**2 / 2], [np.eye(6) * dt**2 / 2, np.eye(6) * dt]]
    )
    h = np.hstack([np.eye(6), np.zeros((6, 6))])
    v = z - h @ f @ x
    s0 = h @ f @ pcov @ f.T @ h.T + r
    hq = h @ q1 @ h.T
    expected = []
    for g, q0 in (
        (slice(0, 3), p.accel_psd_rotation_rad2_s3),
        (slice(3, 6), p.accel_psd_translation_mm2_s3),
    ):
        star = (v[g] @ v[g] - np.trace(s0[g, g])) / np.trace(hq[g, g])
        a = 1 - np.exp(-dt / 0.05)
        expected.append((1 - a) * q0 + a * star)
    lo = [p.min_accel_psd_rotation_rad2_s3, p.min_accel_psd_translation_mm2_s3]
    hi = [p.max_accel_psd_rotation_rad2_s3, p.max_accel_psd_translation_mm2_s3]
    est.update(samples[1])
    np.testing.assert_allclose(est.densities, np.clip(expected, lo, hi), rtol=1e-9)


def test_densities_fall_on_a_still_head_and_rise_when_it_moves() -> None:
    still_setup, still = _samples(400, 0.0)
    est = AdaptiveCvEstimator()
    est.reset(still_setup)
    for s in still:
        est.update(s)
    q_still = est.densities
    moving_setup, moving = _samples(400, 6.0)
    est.reset(moving_setup)
    for s in moving:
        est.update(s)
    q_moving = est.densities
    assert q_still[1] < AdaptiveCvParams().accel_psd_translation_mm2_s3
    assert q_moving[1] > 10 * q_still[1]


def test_first_samples_without_a_fit() -> None:
    """Occluded first samples (all NaN) leave no history to match against: no error."""
    setup, samples = _samples(80, 0.5)
    est = AdaptiveCvEstimator()
    est.reset(setup)
    for k, s in enumerate(samples):
        y = np.full_like(np.asarray(s.y), np.nan) if k < 3 else s.y
        est.update(replace(s, y=y))
    pose = est.predict(samples[-1].t_s + 0.005)
    assert np.all(np.isfinite(pose.rotation)) and np.all(np.isfinite(pose.translation_mm))


def test_adaptive_passes_check_estimator() -> None:
    check_estimator(AdaptiveCvEstimator)


def test_bounds_must_be_ordered() -> None:
    with pytest.raises(ValueError, match="must not exceed"):
        AdaptiveCvParams(
            min_accel_psd_translation_mm2_s3=10.0, max_accel_psd_translation_mm2_s3=1.0
        )
