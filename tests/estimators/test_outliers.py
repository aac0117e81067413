"""The outlier gate: it removes a displaced point, keeps clean samples, and helps the estimators."""

import numpy as np

from mrisim.estimators import build_estimator
from mrisim.estimators.feed import track
from mrisim.estimators.outliers import gate_outliers
from mrisim.motion.components import NodMotion
from mrisim.motion.model import build_motion
from mrisim.run.metrics import pose_errors
from mrisim.tracker.model import TrackerConfig, simulate_tracking
from mrisim.tracker.noise import OutlierModel


def _motion(duration_s=1.0):
    nod = NodMotion(amplitude_deg=4.0, onset_s=0.1, duration_s=0.6, translation_mm=(1, 2, 0))
    return build_motion([nod], duration_s=duration_s, rng=np.random.default_rng(0))


def test_a_displaced_point_is_removed_whichever_it_is():
    motion = _motion()
    setup, samples = simulate_tracking(motion, TrackerConfig(), 1.0, np.random.default_rng(1))
    for item in range(6):
        y = np.array(samples[50].y)
        shift = np.array([3.0, -4.0, 0.0]) if item < 4 else np.array([0.6, 0.0, -0.8])
        y[3 * item : 3 * item + 3] += shift  # 5 mm (points) or 1 unit (vectors)
        gated = gate_outliers(y, setup, 6.0)
        assert gated.rejected == 1
        assert np.isnan(gated.y[3 * item : 3 * item + 3]).all()
        assert np.isfinite(np.delete(gated.y, range(3 * item, 3 * item + 3))).all()


def test_clean_samples_pass_the_gate():
    setup, samples = simulate_tracking(_motion(), TrackerConfig(), 1.0, np.random.default_rng(2))
    assert sum(gate_outliers(s.y, setup, 6.0).rejected for s in samples) == 0


def test_the_gate_keeps_the_errors_of_every_filter_near_the_outlier_free_run():
    """1% outliers of 5 mm: gated errors within 1.5x of the clean run, ungated ones worse."""
    motion = _motion(1.0)
    times = np.arange(200) * 0.005
    rot, d = motion.rotations_translations(times)
    clean_cfg = TrackerConfig()
    dirty_cfg = TrackerConfig(outliers=OutlierModel(0.01, 5.0))
    runs = {}
    for label, cfg in (("clean", clean_cfg), ("dirty", dirty_cfg)):
        setup, samples = simulate_tracking(motion, cfg, times[-1], np.random.default_rng(3))
        for kind, params in (("static", {"fit": "rigid"}), ("ukf", {}), ("kalman_cv", {})):
            for gate in (None, 6.0):
                est = build_estimator(kind, {**params, "outlier_sigma": gate})
                r, t, _ = track(est, setup, samples, times)
                err = pose_errors(r, t, rot, d)
                runs[(label, kind, gate)] = (err[0].mean(), err[1].mean())
    for kind in ("static", "ukf", "kalman_cv"):
        base = np.array(runs[("clean", kind, 6.0)])
        assert np.all(np.array(runs[("dirty", kind, 6.0)]) < 1.5 * base), kind
        assert np.all(np.array(runs[("dirty", kind, None)]) > np.array(runs[("dirty", kind, 6.0)]))


def test_gated_rotation_is_still_a_rotation():
    setup, samples = simulate_tracking(_motion(), TrackerConfig(), 1.0, np.random.default_rng(4))
    y = np.array(samples[10].y)
    y[:12] += 50.0  # every point far off: nothing can be trusted, the gate stops
    gated = gate_outliers(y, setup, 6.0)
    assert gated.fit is None or np.allclose(
        gated.fit.pose.rotation @ gated.fit.pose.rotation.T, np.eye(3)
    )
