import numpy as np
from scipy.spatial.transform import Rotation

from mrisim.tracker.model import TrackerConfig, simulate_tracking
from mrisim.tracker.samples import default_points_mm, default_vectors, observation_matrix


class Turning:
    """Rotation about z at 10 deg/s and a translation ramp: a test-local truth."""

    def rotations_translations(self, t_s):
        angle = np.radians(10 * np.asarray(t_s, dtype=float))
        rot = Rotation.from_rotvec(np.outer(angle, [0, 0, 1])).as_matrix()
        d = np.stack([t_s, -2 * np.asarray(t_s), 0 * np.asarray(t_s)], axis=1)
        return rot.reshape(-1, 3, 3), d


def test_observation_matrix_matches_direct_computation():
    p0, v0 = default_points_mm(), default_vectors()
    b = observation_matrix(p0, v0)
    r = Rotation.random(random_state=3).as_matrix()
    d = np.array([1.0, -2.0, 3.0])
    x = np.concatenate([r.reshape(9, order="F"), d])
    points = r @ p0 + d[:, None]
    vecs = r @ v0
    expected = np.concatenate([points.T.ravel(), vecs.T.ravel()])
    assert np.allclose(b @ x, expected)


def test_simulated_samples_timing_noise_and_reference():
    cfg = TrackerConfig(sigma_points_mm=0.0, sigma_vectors=0.0, period_s=0.01, latency_s=0.02)
    setup, samples = simulate_tracking(Turning(), cfg, 1.0, np.random.default_rng(0))
    assert len(samples) == 101
    assert np.isclose(samples[5].t_s, 0.05) and np.isclose(samples[5].arrival_s, 0.07)
    # Noise-free: the reference is the geometry and each sample equals B x(t).
    assert np.allclose(setup.points_mm, cfg.points_mm)
    rot, d = Turning().rotations_translations(np.array([samples[40].t_s]))
    x = np.concatenate([rot[0].reshape(9, order="F"), d[0]])
    assert np.allclose(setup.observation_matrix @ x, samples[40].y)


def test_noise_level_and_dropouts():
    cfg = TrackerConfig(sigma_points_mm=0.5, sigma_vectors=0.05, dropout_probability=0.2)
    setup, samples = simulate_tracking(Turning(), cfg, 2.0, np.random.default_rng(1))
    y = np.array([s.y for s in samples])
    b = setup.observation_matrix
    assert not np.isnan(y[0]).any()  # the reference sample is whole
    frac = np.isnan(y[1:]).mean()
    assert 0.17 < frac < 0.23
    # Residuals against the geometry-based truth have the configured sigmas.
    b_true = observation_matrix(cfg.points_mm, cfg.vectors)
    t = np.array([s.t_s for s in samples])
    rot, d = Turning().rotations_translations(t)
    x = np.concatenate([rot.transpose(0, 2, 1).reshape(-1, 9), d], axis=1)
    res = y - x @ b_true.T
    n_pts = 3 * cfg.points_mm.shape[1]
    assert np.isclose(np.nanstd(res[:, :n_pts]), 0.5, rtol=0.1)
    assert np.isclose(np.nanstd(res[:, n_pts:]), 0.05, rtol=0.1)
    assert b.shape == b_true.shape
