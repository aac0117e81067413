"""Every built-in under missing data, occlusions and jittered time stamps.

What is checked against what: each estimator's errors with the fault against
its own errors without it on the same motion and noise (the tracker draws
the faults after the white noise, so the noise is the same), and the
estimators' contract (a finite rigid pose, always).
"""

import numpy as np
import pytest

from mrisim.estimators import build_estimator
from mrisim.estimators.contract import check_pose
from mrisim.estimators.feed import SampleFeed, track
from mrisim.motion.components import NodMotion
from mrisim.motion.model import build_motion
from mrisim.run.metrics import pose_errors
from mrisim.tracker.model import TrackerConfig, simulate_tracking
from mrisim.tracker.samples import TrackerSample
from mrisim.tracker.timing import TimingModel

ESTIMATORS = [
    ("static", {"fit": "rigid"}),
    ("ukf", {}),
    ("kalman_cv", {}),
    ("hankel", {"window": 10}),
]


def _motion(duration_s):
    nod = NodMotion(
        axis=(0.2, 0.1, 1.0),
        amplitude_deg=4.0,
        onset_s=0.2,
        duration_s=0.8,
        translation_mm=(2.0, -1.0, 0.5),
    )
    return build_motion([nod], duration_s=duration_s, rng=np.random.default_rng(0))


def _errors(kind, params, config, n=240, seed=1):
    motion = _motion(n * 0.005)
    times = np.arange(n) * 0.005
    setup, samples = simulate_tracking(motion, config, times[-1], np.random.default_rng(seed))
    rot, d = motion.rotations_translations(times)
    r, t, _ = track(build_estimator(kind, params), setup, samples, times)
    rot_err, trans_err = pose_errors(r, t, rot, d)
    return rot_err[20:].mean(), trans_err[20:].mean()


@pytest.mark.parametrize(("kind", "params"), ESTIMATORS)
def test_five_percent_dropout_costs_at_most_half_again(kind, params):
    clean = _errors(kind, params, TrackerConfig())
    dropped = _errors(kind, params, TrackerConfig(dropout_probability=0.05))
    assert dropped[0] <= 1.5 * clean[0] and dropped[1] <= 1.5 * clean[1]


def test_the_papers_affine_static_fit_is_kept_and_still_blows_up_under_dropout():
    clean = _errors("static", {}, TrackerConfig())
    dropped = _errors("static", {}, TrackerConfig(dropout_probability=0.05))
    assert dropped[0] > 3 * clean[0]


@pytest.mark.parametrize(("kind", "params"), ESTIMATORS)
def test_every_estimator_recovers_after_an_occlusion_burst(kind, params):
    """A held, turned head; samples 100-199 (0.5 s) lost; 0.1 s later the error is back.

    Recovery time: the hankel window needs window // 2 + 1 non-empty samples
    again (6 samples at w = 10), the filters a few updates.
    """
    hold = NodMotion(axis="z", amplitude_deg=3.0, onset_s=0.0, duration_s=0.2, hold_s=10.0)
    motion = build_motion([hold], duration_s=1.6, rng=np.random.default_rng(0))
    times = np.arange(320) * 0.005
    setup, samples = simulate_tracking(motion, TrackerConfig(), times[-1], np.random.default_rng(2))
    empty = np.full(samples[0].y.shape, np.nan)
    for k in range(100, 200):
        samples[k] = TrackerSample(samples[k].t_s, samples[k].arrival_s, empty)
    est = build_estimator(kind, params)
    feed = SampleFeed(est, setup, samples)
    rot, d = motion.rotations_translations(times)
    rot_hat, d_hat = np.empty_like(rot), np.empty_like(d)
    for s, t in enumerate(times):
        pose, _ = feed.step(float(t))
        check_pose(pose, kind, s)
        rot_hat[s], d_hat[s] = pose.rotation, pose.translation_mm
    rot_err, _ = pose_errors(rot_hat, d_hat, rot, d)
    before = rot_err[60:100].mean()
    after = rot_err[222:320].mean()  # from 0.1 s after the burst
    assert after <= 2.0 * before + 0.02, (kind, before, after)


@pytest.mark.parametrize(("kind", "params"), ESTIMATORS)
def test_jittered_time_stamps_lose_no_sample(kind, params):
    """Stamps jittered by 1 ms (a fifth of a period) cost little and drop nothing."""
    clean = _errors(kind, params, TrackerConfig())
    jittered = _errors(kind, params, TrackerConfig(timing=TimingModel(sample_jitter_s=0.001)))
    assert jittered[0] <= 1.5 * clean[0] + 0.02 and jittered[1] <= 1.5 * clean[1] + 0.02


def test_hankel_gives_every_jittered_sample_its_own_slot():
    from mrisim.estimators.hankel import HankelEstimator

    config = TrackerConfig(timing=TimingModel(sample_jitter_s=0.0015))
    setup, samples = simulate_tracking(_motion(0.3), config, 0.3, np.random.default_rng(3))
    est = HankelEstimator(window=10)
    est.reset(setup)
    for s in samples:
        est.update(s)
    assert est._n_slots == len(samples)  # no sample dropped, no gap inserted
