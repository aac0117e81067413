"""The spoke model against brute-force integration of a moved object."""

import numpy as np
from scipy.special import j1

from mrisim.geometry.pose import Pose
from mrisim.scanner.scanner import acquire
from mrisim.scanner.spoke_physics import PlanarPhysics

A_MM, B_MM, ALPHA_RAD, CENTRE_MM = 6.0, 3.0, 0.4, np.array([4.0, -2.0])


class Ellipse:
    """A test-local ellipse with the textbook closed-form transform (REFERENCES.md)."""

    def kspace(self, kx, ky):
        kx, ky = np.asarray(kx, float), np.asarray(ky, float)
        u = np.cos(ALPHA_RAD) * kx + np.sin(ALPHA_RAD) * ky
        v = -np.sin(ALPHA_RAD) * kx + np.cos(ALPHA_RAD) * ky
        rho = np.sqrt((A_MM * u) ** 2 + (B_MM * v) ** 2)
        safe = np.where(rho > 0, rho, 1.0)
        core = np.where(rho > 0, A_MM * B_MM * j1(2 * np.pi * safe) / safe, np.pi * A_MM * B_MM)
        return core * np.exp(-2j * np.pi * (kx * CENTRE_MM[0] + ky * CENTRE_MM[1]))


def _inside_reference_ellipse(x, y):
    dx, dy = x - CENTRE_MM[0], y - CENTRE_MM[1]
    u = np.cos(ALPHA_RAD) * dx + np.sin(ALPHA_RAD) * dy
    v = -np.sin(ALPHA_RAD) * dx + np.cos(ALPHA_RAD) * dy
    return (u / A_MM) ** 2 + (v / B_MM) ** 2 <= 1.0


def _rot2(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def brute_force_spoke(k_nom, true_angle, true_d, hat_angle, hat_d, h=0.02):
    """What the scanner measures: integral of m_t(r) exp(-i 2 pi (R_hat k).(r - d_hat)) dr."""
    g = np.arange(-20, 20, h) + h / 2
    x, y = np.meshgrid(g, g, indexing="xy")
    # m_t(r) = m(R^T (r - d)): evaluate the reference indicator at moved-back points.
    back = _rot2(-true_angle) @ np.stack([x.ravel() - true_d[0], y.ravel() - true_d[1]])
    inside = _inside_reference_ellipse(back[0], back[1])
    rx, ry = x.ravel()[inside], y.ravel()[inside]
    k_phys = _rot2(hat_angle) @ k_nom
    phase = k_phys[0][:, None] * (rx - hat_d[0]) + k_phys[1][:, None] * (ry - hat_d[1])
    return np.exp(-2j * np.pi * phase).sum(axis=1) * h * h


def _pose(angle_rad, d_xy):
    rot = np.eye(3)
    rot[:2, :2] = _rot2(angle_rad)
    return Pose(rot, [d_xy[0], d_xy[1], 0.0])


K_NOM = np.stack([np.linspace(-0.15, 0.15, 7), np.linspace(0.05, -0.1, 7)])


def test_rigid_motion_identity_uncorrected():
    # No correction: s(k) = M_t(k) = exp(-i 2 pi k.d) M(R^T k).
    theta, d = np.radians(8.0), np.array([1.5, -2.5])
    model = PlanarPhysics(Ellipse()).signal(K_NOM, _pose(theta, d), Pose.identity())
    ref = brute_force_spoke(K_NOM, theta, d, 0.0, np.zeros(2))
    assert np.max(np.abs(model - ref)) < 2e-3 * np.pi * A_MM * B_MM


def test_partial_correction_matches_scanner_integral():
    theta, d = np.radians(8.0), np.array([1.5, -2.5])
    hat_theta, hat_d = np.radians(5.0), np.array([1.0, -1.0])
    model = PlanarPhysics(Ellipse()).signal(K_NOM, _pose(theta, d), _pose(hat_theta, hat_d))
    ref = brute_force_spoke(K_NOM, theta, d, hat_theta, hat_d)
    assert np.max(np.abs(model - ref)) < 2e-3 * np.pi * A_MM * B_MM


def test_perfect_correction_gives_motion_free_spoke_exactly():
    pose = _pose(np.radians(12.0), [3.0, 4.0])
    model = PlanarPhysics(Ellipse()).signal(K_NOM, pose, pose)
    np.testing.assert_array_equal(model, Ellipse().kspace(K_NOM[0], K_NOM[1]))


def test_oracle_acquisition_is_the_gold_standard_bit_for_bit(small_scenario):
    from mrisim.run.builder import run_scenario
    from mrisim.scenario import parse_scenario

    small_scenario["estimators"] = ["oracle", "none"]
    small_scenario["motion"].append({"type": "drift", "rate_deg_per_s": [0.5, -1.0, 2.0]})
    run = run_scenario(parse_scenario(small_scenario))
    oracle = run.estimators["oracle"]
    np.testing.assert_array_equal(oracle.acquisition.kspace, run.gold_kspace)
    assert oracle.nrmse == 0.0 and oracle.ssim == 1.0
    assert run.estimators["none"].nrmse > 0.1


class _ZeroesMissing:
    """A careless plug-in: it writes into the sample it is handed."""

    name = "zeroes_missing"

    def reset(self, setup):
        self.pose = Pose.identity()

    def update(self, sample):
        y = sample.y
        y[np.isnan(y)] = 0.0

    def predict(self, t_s):
        return self.pose


def test_an_estimator_cannot_change_what_the_next_one_sees(small_scenario):
    from mrisim.run.builder import prepare

    small_scenario["tracker"]["dropout_probability"] = 0.1
    from mrisim.scenario import parse_scenario

    inputs = prepare(parse_scenario(small_scenario))
    sample = inputs.samples[5]
    assert np.isnan(sample.y).any()
    for array in (sample.y, inputs.setup.points_mm, inputs.setup.vectors):
        assert not array.flags.writeable
    assert not inputs.setup.observation_matrix.flags.writeable
    assert not inputs.setup.noise_sigma.flags.writeable
    with np.testing.assert_raises_regex(ValueError, "read-only"):
        _ZeroesMissing().update(sample)
    assert np.isnan(sample.y).any()


class _Recorder:
    """Records each update and, at each predict, the newest arrival it was given."""

    name = "recorder"

    def __init__(self):
        self.updates = []
        self.newest_arrival_at_predict = []

    def reset(self, setup):
        self.updates.clear()

    def update(self, sample):
        self.updates.append((sample.t_s, sample.arrival_s))

    def predict(self, t_s):
        newest = self.updates[-1][1] if self.updates else -np.inf
        self.newest_arrival_at_predict.append((t_s, newest))
        return Pose.identity()


class _Still:
    def rotations_translations(self, t_s):
        n = len(t_s)
        return np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), np.zeros((n, 3))


def test_loop_feeds_only_arrived_samples_each_once_in_order():
    from mrisim.tracker.model import TrackerConfig, simulate_tracking

    tr, n_spokes = 0.005, 21
    cfg = TrackerConfig(period_s=tr, latency_s=2 * tr)
    setup, samples = simulate_tracking(_Still(), cfg, (n_spokes - 1) * tr, np.random.default_rng(0))
    rec = _Recorder()
    times = np.arange(n_spokes) * tr
    k = np.zeros((n_spokes, 3))
    res = acquire(
        PlanarPhysics(Ellipse()),
        k,
        k,
        times,
        np.broadcast_to(np.eye(3), (n_spokes, 3, 3)),
        np.zeros((n_spokes, 3)),
        rec,
        setup,
        samples,
        label="rec",
    )
    # Latency two spokes: by the last spoke (time 20 tr) samples 0..18 have arrived.
    assert [t for t, _ in rec.updates] == [s.t_s for s in samples[:19]]
    for t_s, newest in rec.newest_arrival_at_predict:
        assert newest <= t_s + 1e-12
    assert res.kspace.shape == (n_spokes, 3)
    assert np.all(res.step_ms >= 0)
