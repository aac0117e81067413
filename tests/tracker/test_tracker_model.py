"""The realistic tracker: noise statistics, rates and timing against what was asked for."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mrisim.tracker.calibration import CalibrationError
from mrisim.tracker.loss import OcclusionModel
from mrisim.tracker.model import TrackerConfig, simulate_tracking
from mrisim.tracker.noise import NoiseModel, OutlierModel
from mrisim.tracker.samples import default_points_mm, default_vectors, observation_matrix
from mrisim.tracker.timing import TimingModel, sample_times


class Held:
    """A pose reached at t = 0 and held (the reference is the pose at t = 0: identity)."""

    def __init__(self, rot_deg=(0.0, 0.0, 0.0), d_mm=(0.0, 0.0, 0.0)):
        self.rot = Rotation.from_euler("xyz", rot_deg, degrees=True).as_matrix()
        self.d = np.asarray(d_mm, dtype=float)

    def rotations_translations(self, t_s):
        n = np.asarray(t_s).size
        return np.repeat(self.rot[None], n, axis=0), np.repeat(self.d[None], n, axis=0)


def _noise(config, duration_s, seed=0):
    """Samples minus their noise-free values (reference geometry), (n, m)."""
    cfg = replace(config, reference="geometry")
    setup, samples = simulate_tracking(Held(), cfg, duration_s, np.random.default_rng(seed))
    y = np.array([s.y for s in samples])
    clean = observation_matrix(cfg.points_mm, cfg.vectors) @ np.r_[np.eye(3).ravel(), 0, 0, 0]
    return y - clean, setup


def test_the_ideal_tracker_is_white_noise_drawn_as_before():
    """Independent reference: the noise is one standard-normal draw times sigma, then dropouts."""
    cfg = TrackerConfig(sigma_points_mm=0.2, sigma_vectors=0.05, dropout_probability=0.1)
    setup, samples = simulate_tracking(Held(), cfg, 0.5, np.random.default_rng(7))
    rng = np.random.default_rng(7)
    n, m = len(samples), 18
    sigma = np.r_[np.full(12, 0.2), np.full(6, 0.05)]
    clean = observation_matrix(cfg.points_mm, cfg.vectors) @ np.r_[np.eye(3).ravel(), 0, 0, 0]
    expected = clean + rng.standard_normal((n, m)) * sigma
    missing = rng.random((n, m)) < 0.1
    missing[0] = False
    expected[missing] = np.nan
    got = np.array([s.y for s in samples])
    assert np.array_equal(got, expected, equal_nan=True)
    assert [s.t_s for s in samples] == [k * 0.005 for k in range(n)]


@pytest.mark.parametrize("fraction", [1.0, 0.5])
def test_correlated_noise_has_the_requested_autocorrelation(fraction):
    """Lag-k autocorrelation of the noise: f exp(-k T / tau) (an Ornstein-Uhlenbeck process)."""
    tau, period = 0.02, 0.005
    cfg = TrackerConfig(
        sigma_points_mm=0.1,
        sigma_vectors=0.1,
        period_s=period,
        noise=NoiseModel(correlation_s=tau, correlated_fraction=fraction),
    )
    e, setup = _noise(cfg, 100.0)
    e = e[1:] / 0.1
    assert np.isclose(e.std(), 1.0, rtol=0.02)  # the total sigma is unchanged
    for k in (1, 2, 4):
        lag = np.mean([np.corrcoef(e[:-k, j], e[k:, j])[0, 1] for j in range(e.shape[1])])
        assert np.isclose(lag, fraction * np.exp(-k * period / tau), atol=0.015)
    assert np.allclose(setup.noise_sigma, 0.1)


def test_anisotropic_noise_is_given_in_the_tracker_frame():
    """Depth (tracker z) 3x worse, tracker z along scanner y: covariance sigma^2 diag(1, 9, 1)."""
    frame = Rotation.from_euler("x", -90, degrees=True).as_matrix()
    assert np.allclose(frame @ [0, 0, 1], [0, 1, 0])
    cfg = TrackerConfig(
        sigma_points_mm=0.1,
        sigma_vectors=0.02,
        noise=NoiseModel(anisotropy=(1.0, 1.0, 3.0), frame_rotation=frame),
    )
    e, setup = _noise(cfg, 50.0)
    for block, sigma in ((e[1:, :12], 0.1), (e[1:, 12:], 0.02)):
        cov = np.cov(block.reshape(-1, 3).T) / sigma**2
        assert np.allclose(np.diag(cov), [1.0, 9.0, 1.0], rtol=0.05)
        assert np.abs(cov - np.diag(np.diag(cov))).max() < 0.1
    assert np.allclose(setup.noise_sigma[:3], [0.1, 0.3, 0.1])
    assert np.allclose(setup.noise_sigma[12:15], [0.02, 0.06, 0.02])


def test_outliers_have_the_requested_rate_and_size():
    cfg = TrackerConfig(
        sigma_points_mm=0.001, sigma_vectors=0.001, outliers=OutlierModel(0.05, 5.0, 0.0)
    )
    e, _ = _noise(cfg, 50.0)
    size = np.linalg.norm(e.reshape(len(e), -1, 3), axis=2)
    points, vectors = size[:, :4], size[:, 4:]
    hit = points > 1.0
    assert not hit[0].any()  # the reference sample is clean
    assert np.isclose(hit[1:].mean(), 0.05, atol=0.004)
    assert np.allclose(points[hit], 5.0, atol=0.01)
    assert vectors.max() < 0.01  # outlier_vectors 0: vectors are never outliers


def test_occlusion_bursts_have_the_requested_rate_and_length():
    """Lost fraction r D / (1 + r D); runs of empty samples D / T long on average."""
    rate, mean_s, period = 2.0, 0.1, 0.005
    cfg = TrackerConfig(period_s=period, occlusions=OcclusionModel(rate, mean_s))
    _, samples = simulate_tracking(Held(), cfg, 600.0, np.random.default_rng(3))
    empty = np.array([np.isnan(s.y).all() for s in samples])
    assert not empty[0] and not np.isnan(samples[0].y).any()
    assert np.isclose(empty.mean(), rate * mean_s / (1 + rate * mean_s), rtol=0.05)
    edges = np.diff(np.r_[0, empty.astype(int), 0])
    runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert np.isclose(runs.mean() * period, mean_s, rtol=0.08)
    partial = np.array([np.isnan(s.y).any() and not np.isnan(s.y).all() for s in samples])
    assert not partial.any()  # bursts lose whole samples only


def test_dropout_rate_with_occlusions_off():
    cfg = TrackerConfig(dropout_probability=0.05)
    _, samples = simulate_tracking(Held(), cfg, 20.0, np.random.default_rng(4))
    y = np.array([s.y for s in samples])
    assert np.isclose(np.isnan(y[1:]).mean(), 0.05, atol=0.003)


def test_timing_jitter_latency_jitter_and_clock_offset():
    period, latency = 0.01, 0.02
    timing = TimingModel(sample_jitter_s=0.001, latency_jitter_s=0.003, clock_offset_s=-0.007)
    times = sample_times(20000, period, latency, timing, np.random.default_rng(5))
    nominal = np.arange(20000) * period
    jitter = times.taken_s - nominal
    assert jitter[0] == 0.0
    assert np.isclose(jitter[1:].std(), 0.001, rtol=0.03)
    assert np.abs(jitter).max() <= period / 3 + 1e-15
    assert np.allclose(times.stamp_s - times.taken_s, -0.007)
    assert np.all(np.diff(times.arrival_s) >= 0)  # first in, first out
    delay = times.arrival_s - times.taken_s
    assert delay.min() >= 0
    # FIFO delivery only delays: without it the delay is latency + N(0, 3 ms), cut at 0.
    assert latency - 0.0002 < np.median(delay) < latency + 0.002


def test_the_estimators_see_stamps_on_the_tracker_clock_and_arrivals_on_the_scanner_clock():
    offset, latency = 0.004, 0.01
    cfg = TrackerConfig(latency_s=latency, timing=TimingModel(clock_offset_s=offset))
    _, samples = simulate_tracking(Held(), cfg, 0.1, np.random.default_rng(0))
    for k, s in enumerate(samples):
        assert np.isclose(s.t_s, k * 0.005 + offset)
        assert np.isclose(s.arrival_s, k * 0.005 + latency)


def test_sample_jitter_moves_the_time_the_truth_is_taken_at():
    """A moving head is sampled at its jittered times, and stamped with them."""

    class Ramp:
        def rotations_translations(self, t_s):
            t = np.asarray(t_s, dtype=float)
            return np.repeat(np.eye(3)[None], t.size, axis=0), np.outer(t, [10.0, 0.0, 0.0])

    cfg = TrackerConfig(
        sigma_points_mm=0.0,
        sigma_vectors=0.0,
        reference="geometry",
        timing=TimingModel(sample_jitter_s=0.001),
    )
    _, samples = simulate_tracking(Ramp(), cfg, 0.5, np.random.default_rng(2))
    p0 = default_points_mm()
    for s in samples:
        assert np.allclose(s.y[:12].reshape(-1, 3).T, p0 + np.array([[10.0 * s.t_s], [0], [0]]))
    stamps = np.array([s.t_s for s in samples])
    assert np.abs(stamps - np.arange(len(samples)) * 0.005).max() > 1e-4


def test_calibration_error_makes_the_seen_motion_E_R_E_transposed():
    """Closed form (Zahneisen et al. 2014): rotation E R E^T, translation E d + (I - E R E^T) t."""
    e_rot = Rotation.from_euler("xyz", [1.0, -2.0, 1.5], degrees=True).as_matrix()
    e_t = np.array([2.0, -1.0, 3.0])
    head = Held(rot_deg=(4.0, -3.0, 6.0), d_mm=(1.0, 2.0, -1.5))
    cfg = TrackerConfig(
        sigma_points_mm=0.0,
        sigma_vectors=0.0,
        calibration=CalibrationError(rotation=e_rot, translation_mm=e_t),
    )
    for reference in ("first_measurement", "geometry"):

        class Moving(Held):
            def rotations_translations(self, t_s):
                t = np.asarray(t_s, dtype=float)
                rot, d = head.rotations_translations(t)
                rot[t == 0], d[t == 0] = np.eye(3), 0.0  # at the reference pose at t = 0
                return rot, d

        setup, samples = simulate_tracking(
            Moving(), replace(cfg, reference=reference), 0.02, np.random.default_rng(0)
        )
        # The reference the estimators get is the geometry as reported: E P0.
        assert np.allclose(setup.points_mm, e_rot @ default_points_mm() + e_t[:, None])
        assert np.allclose(setup.vectors, e_rot @ default_vectors())
        # Any fit of a later sample recovers exactly the closed form (noise-free, rank 12).
        x = np.linalg.lstsq(setup.observation_matrix, samples[2].y, rcond=None)[0]
        seen_rot, seen_d = x[:9].reshape(3, 3, order="F"), x[9:]
        expected_rot = e_rot @ head.rot @ e_rot.T
        assert np.allclose(seen_rot, expected_rot, atol=1e-12)
        assert np.allclose(seen_d, e_rot @ head.d + (np.eye(3) - expected_rot) @ e_t, atol=1e-10)
