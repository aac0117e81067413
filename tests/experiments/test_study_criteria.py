"""Tests for mrisim.experiments.study.criteria: MFT, criteria 1 and 2, convergence, static's jitter.

References are hand computations on hand-built trajectories and the
closed-form covariance of the weighted least-squares fit, never the code under
test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from study_helpers import rot_z

import mrisim.experiments.study as study
from mrisim.estimators import build_estimator
from mrisim.estimators.feed import track
from mrisim.experiments.study import (
    CriteriaSpec,
    convergence_times,
    criterion1_mae,
    criterion2_std,
    predicted_observations,
    segment_motion,
)
from mrisim.geometry.pose import Pose
from mrisim.motion.model import build_motion
from mrisim.tracker.model import TrackerConfig, simulate_tracking

# --------------------------------------------------------------------------- MFT


def test_segment_motion_against_a_hand_built_trajectory():
    t = np.arange(201) * 0.1  # 0 .. 20 s
    angle = np.zeros_like(t)
    angle[(t > 5.0 - 1e-9) & (t < 6.0 + 1e-9)] = np.linspace(0.0, 1.0, 11)  # ramp 5-6 s
    angle[(t > 6.0) & (t < 6.5 + 1e-9)] = 1.0  # a 0.5 s pause: part of the movement
    ramp2 = (t > 6.5 - 1e-9) & (t < 7.0 + 1e-9)
    angle[ramp2] = np.linspace(1.0, 2.0, ramp2.sum())
    angle[t > 7.0 + 1e-9] = 2.0
    d = np.zeros((t.size, 3))
    d[t >= 15.0 - 1e-9, 0] = np.minimum((t[t >= 15.0 - 1e-9] - 15.0) * 1.0, 0.5)  # 15-15.5 s
    crit = CriteriaSpec(settle_s=2.0, warmup_s=1.0, min_still_s=1.0)
    seg = segment_motion(t, rot_z(angle), d, crit)

    # Hand: a sample moves if an interval next to it moves; samples 50..70 (5.0-7.0 s,
    # the pause included) and 150..155 (15.0-15.5 s) move.
    moving = np.zeros(t.size, bool)
    moving[50:71] = True
    moving[150:156] = True
    np.testing.assert_array_equal(seg.moving, moving)
    assert seg.movements == [(50, 71), (150, 156)]
    assert seg.still_after == [(71, 150), (156, 201)]
    # MFT: 1.0-4.9 s (after the warm-up, before the first movement), 9.0-14.9 s
    # (2 s after the movement that ends at 7.0 s) and 17.5-20 s.
    mft = np.zeros(t.size, bool)
    mft[10:50] = True
    mft[90:150] = True
    mft[175:201] = True
    np.testing.assert_array_equal(seg.mft, mft)
    assert seg.mft_segments == [(10, 50), (90, 150), (175, 201)]


def test_segment_motion_speed_thresholds():
    t = np.arange(101) * 0.1
    d = np.zeros((t.size, 3))
    d[:, 1] = 0.004 * t  # 0.004 mm/s: still under 0.01 mm/s, moving under 0.001 mm/s
    rot = rot_z(np.zeros(t.size))
    slow = segment_motion(t, rot, d, CriteriaSpec(warmup_s=0.0))
    assert slow.mft.all() and not slow.movements
    strict = segment_motion(t, rot, d, CriteriaSpec(still_mm_per_s=0.001, warmup_s=0.0))
    assert strict.moving.all() and not strict.mft.any()


def test_a_movement_that_runs_to_the_end_has_an_empty_still_run():
    t = np.arange(51) * 0.1  # 0 .. 5 s, moving from 4 s to the end
    d = np.zeros((t.size, 3))
    d[40:, 0] = (t[40:] - 4.0) * 1.0
    crit = CriteriaSpec(settle_s=1.0, warmup_s=0.0, min_still_s=1.0)
    rot = rot_z(np.zeros(t.size))
    seg = segment_motion(t, rot, d, crit)
    assert seg.movements == [(40, 51)] and seg.still_after == [(51, 51)]
    assert convergence_times(t, rot, d, rot, d, seg, crit) == []


# --------------------------------------------------------------------------- criteria


def test_predicted_observations_match_the_pose_state_vector():
    rng = np.random.default_rng(0)
    b = rng.standard_normal((18, 12))
    rots = Rotation.random(4, random_state=1).as_matrix()
    ds = rng.standard_normal((4, 3))
    got = predicted_observations(rots, ds, b)
    for k in range(4):
        np.testing.assert_allclose(got[k], b @ Pose(rots[k], ds[k]).state_vector(), atol=1e-12)


def test_criterion1_by_hand():
    pred = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [0.0, 0.0]])
    meas = np.array([[1.5, np.nan], [2.0, 4.0], [9.0, 9.0], [1.0, 1.0]])
    mask = np.array([True, True, False, True])
    # |diffs| used: 0.5 (NaN dropped), 1.0, 0.0, 1.0, 1.0 -> 3.5 / 5
    assert criterion1_mae(pred, meas, mask) == pytest.approx(0.7)
    assert math.isnan(criterion1_mae(pred, meas, np.zeros(4, bool)))


def test_criterion2_by_hand():
    n = 6
    d = np.zeros((n, 3))
    d[:3, 0] = [1.0, 3.0, 2.0]  # segment 1: var(tx) = 2/3, others 0
    d[3:, 1] = [0.0, 0.0, 0.0]
    d[3:, 2] = [5.0, 7.0, 5.0]  # segment 2: var(tz) = 8/9
    angles = np.array([0.2, -0.2, 0.0, 0.0, 0.0, 0.0])  # segment 1: var(rz) = 0.08/3 deg^2
    rots = rot_z(angles)
    std_mm, std_deg = criterion2_std(rots, d, [(0, 3), (3, 6)])
    assert std_mm == pytest.approx(0.5 * (math.sqrt(2 / 9) + math.sqrt(8 / 27)))
    assert std_deg == pytest.approx(0.5 * (math.sqrt(0.08 / 9) + 0.0), rel=1e-6)
    # single-sample segments do not count
    assert criterion2_std(rots, d, [(0, 3), (5, 6)])[0] == pytest.approx(math.sqrt(2 / 9))


def test_convergence_time_of_an_exponential_decay():
    t = np.arange(0, 10.0 + 1e-9, 0.01)
    n = t.size
    moving = t < 2.0 - 1e-9
    seg = study.Segmentation(
        moving=moving,
        mft=~moving,
        movements=[(0, 200)],
        still_after=[(200, n)],
        mft_segments=[(200, n)],
    )
    rot = rot_z(np.zeros(n))
    d_ref = np.zeros((n, 3))
    d_hat = np.zeros((n, 3))
    d_hat[200:, 0] = 0.5 * np.exp(-(t[200:] - 2.0) / 1.0)
    crit = CriteriaSpec(convergence_tol_mm=0.2, convergence_tol_deg=0.2, convergence_smooth_s=0.0)
    (tau,) = convergence_times(t, rot, d_ref, rot, d_hat, seg, crit)
    expected = math.ceil(math.log(2.5) / 0.01 - 1e-9) * 0.01  # first sample with error <= 0.2
    assert tau == pytest.approx(expected, abs=1e-9)
    # an offset that never decays below the tolerance: not converged
    d_hat[200:, 1] = 0.3
    assert convergence_times(t, rot, d_ref, rot, d_hat, seg, crit) == [math.inf]


# --------------------------------------------------------------------------- static jitter


def test_static_criterion2_on_still_data_matches_the_least_squares_covariance():
    """Static's spread = the propagated noise: Cov x = (B^T S^-1 B)^-1, R to first order."""
    config = TrackerConfig(
        sigma_points_mm=0.1,
        sigma_vectors=0.02,
        period_s=0.02,
        latency_s=0.02,
        reference="geometry",
    )
    motion = build_motion([], duration_s=60.0, rng=np.random.default_rng(0))
    setup, samples = simulate_tracking(motion, config, 60.0, np.random.default_rng(7))
    t = np.array([s.t_s for s in samples])
    rot, d, _ = track(build_estimator("static"), setup, samples, t)
    n = t.size
    std_mm, std_deg = criterion2_std(rot[1:], d[1:], [(0, n - 1)])

    b = setup.observation_matrix
    s_inv = np.diag(1.0 / setup.noise_sigma**2)
    cov = np.linalg.inv(b.T @ s_inv @ b)
    expected_mm = math.sqrt(np.mean(np.diag(cov)[9:]))
    # The projection of I + E onto SO(3) is I + (E - E^T) / 2 to first order, so the
    # rotation vector is w = vee((E - E^T) / 2); E = reshape(x[:9], order="F").
    j = np.zeros((3, 9))
    idx = lambda i, k: 3 * k + i  # noqa: E731 - column-major position of R[i, k]
    for row, (i, k) in enumerate([(2, 1), (0, 2), (1, 0)]):
        j[row, idx(i, k)] += 0.5
        j[row, idx(k, i)] -= 0.5
    cov_w = j @ cov[:9, :9] @ j.T
    expected_deg = math.degrees(math.sqrt(np.mean(np.diag(cov_w))))
    assert std_mm == pytest.approx(expected_mm, rel=0.05)
    assert std_deg == pytest.approx(expected_deg, rel=0.05)
