"""The Hankel estimator: warm-up, missing samples, still data, robustness, parameters."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrisim.errors import MrisimInputError
from mrisim.estimators import build_estimator
from mrisim.estimators.hankel import HankelEstimator, solve_window
from mrisim.estimators.hankel.options import AdmmOptions
from mrisim.estimators.static import static_fit
from mrisim.tracker.model import TrackerConfig, simulate_tracking
from mrisim.tracker.samples import TrackerSample


class _Still:
    def rotations_translations(self, t_s):
        n = np.asarray(t_s).size
        return np.repeat(np.eye(3)[None], n, 0), np.tile([1.0, -2.0, 0.5], (n, 1))


def _is_rotation(r: np.ndarray) -> bool:
    return np.allclose(r.T @ r, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(r), 1.0)


def _run(est, setup, samples):
    est.reset(setup)
    poses = []
    for s in samples:
        est.update(s)
        poses.append(est.predict(s.t_s + setup.period_s))
    return poses


def test_warm_up_uses_the_static_fit_of_the_newest_sample():
    rng = np.random.default_rng(0)
    setup, samples = simulate_tracking(_Still(), TrackerConfig(), 0.05, rng)
    est = HankelEstimator(window=10)
    est.reset(setup)
    for s in samples[:11]:  # fewer than w + 1 = 11 samples before the last update
        est.update(s)
        if len(est.iterations) == 0 and s is not samples[10]:
            ref = static_fit(s.y, setup.observation_matrix, weights=1 / setup.noise_sigma)
            pose = est.predict(s.t_s + setup.period_s)
            np.testing.assert_array_equal(pose.rotation, ref.rotation)
            np.testing.assert_array_equal(pose.translation_mm, ref.translation_mm)
    assert est.iterations == []
    est.predict(samples[10].t_s + setup.period_s)
    assert len(est.iterations) == 1


def test_one_solve_per_sample_and_horizon():
    rng = np.random.default_rng(1)
    setup, samples = simulate_tracking(_Still(), TrackerConfig(), 0.06, rng)
    est = HankelEstimator(window=6, admm={"tol": 1e-3})
    est.reset(setup)
    for s in samples:
        est.update(s)
    t_next = samples[-1].t_s + setup.period_s
    est.predict(t_next)
    est.predict(t_next)
    est.predict(samples[-1].t_s)  # h = 0: the denoised newest sample, same window
    assert len(est.iterations) == 1


def test_whole_missing_sample_and_time_gap():
    rng = np.random.default_rng(2)
    setup, samples = simulate_tracking(_Still(), TrackerConfig(), 0.1, rng)
    nan_sample = TrackerSample(samples[12].t_s, samples[12].arrival_s, np.full(18, np.nan))
    stream = samples[:12] + [nan_sample] + samples[13:15] + samples[17:]  # a NaN and a gap
    est = HankelEstimator(window=8, admm={"tol": 1e-3})
    est.reset(setup)
    for s in stream:
        est.update(s)
        pose = est.predict(s.t_s + setup.period_s)
        assert np.all(np.isfinite(pose.rotation)) and np.all(np.isfinite(pose.translation_mm))
        assert _is_rotation(pose.rotation)
        assert np.abs(pose.translation_mm).max() < 0.5  # relative to the first sample
    assert len(est._ys) == 9 and all(np.isfinite(y).all() for y in list(est._ys)[-3:])


def test_still_noisy_data_spread_is_well_below_static():
    rng = np.random.default_rng(3)
    setup, samples = simulate_tracking(_Still(), TrackerConfig(), 0.35, rng)
    hankel = _run(HankelEstimator(window=10, admm={"tol": 1e-3}), setup, samples)[10:]
    static = _run(build_estimator("static"), setup, samples)[10:]
    spread_h = np.std([p.translation_mm for p in hankel], axis=0).max()
    spread_s = np.std([p.translation_mm for p in static], axis=0).max()
    assert spread_h < 0.75 * spread_s  # measured 0.66 at w = 10, eps = sigma


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    scale=st.floats(1e-3, 1e3),
    n_nan=st.integers(0, 30),
    horizon=st.integers(0, 3),
)
def test_random_windows_give_finite_rotations_deterministically(seed, scale, n_nan, horizon):
    rng = np.random.default_rng(seed)
    setup, _ = simulate_tracking(_Still(), TrackerConfig(), 0.0, rng)
    b = setup.observation_matrix
    y = rng.standard_normal((7, 18)) * scale
    y.flat[rng.choice(y.size, n_nan, replace=False)] = np.nan
    first = solve_window(y, b, 0.1, horizon, options=AdmmOptions(max_iter=150))
    again = solve_window(y, b, 0.1, horizon, options=AdmmOptions(max_iter=150))
    assert np.all(np.isfinite(first.x)) and np.isfinite(first.objective)
    np.testing.assert_array_equal(first.x, again.x)
    from mrisim.geometry.pose import Pose

    for col in range(first.x.shape[1]):
        assert _is_rotation(Pose.from_state_vector(first.x[:, col]).rotation)


@pytest.mark.parametrize(
    ("params", "word"),
    [
        ({"window": 7}, "window"),
        ({"window": 0}, "window"),
        ({"eps_sigma": -1.0}, "eps_sigma"),
        ({"eps_mm": 0.0}, "eps_mm"),
        ({"admm": {"max_iter": 0}}, "admm.max_iter"),
        ({"admm": {"max_iter": 2.5}}, "admm.max_iter"),
        ({"admm": {"tol": "x"}}, "admm.tol"),
        ({"admm": {"tol": 0.0}}, "admm.tol"),
        ({"admm": {"relax": 2.5}}, "admm.relax"),
        ({"admm": {"relax": 0.5}}, "admm.relax"),
        ({"admm": {"rho": -1.0}}, "admm.rho"),
        ({"admm": {"adapt_every": -1}}, "admm.adapt_every"),
        ({"active": {"dec_tol": 0.0}}, "active.dec_tol"),
        ({"active": {"max_cg": True}}, "active.max_cg"),
        ({"active": {"cg_tol": 0.5}}, "cg_tol must not exceed cg_tol_max"),
        ({"ipm": {"step_fraction": 1.0}}, "ipm.step_fraction"),
        ({"ipm": {"stat_tol": float("nan")}}, "ipm.stat_tol"),
        ({"admm": {"newton": 1}}, "admm.newton: unknown key"),
        ({"tol": 1e-6}, "tol: unknown key"),  # the flat solver fields are gone
        ({"rho": 10.0}, "rho: unknown key"),
        ({"warm_start": "yes"}, "warm_start"),
        ({"solver": "fast"}, "solver"),
        ({"max_horizon": -2}, "max_horizon"),
    ],
)
def test_bad_parameters_are_input_errors(params, word):
    with pytest.raises(MrisimInputError, match=word):
        build_estimator("hankel", params)


def test_solver_options_are_nested_and_recorded_with_every_default():
    from mrisim.estimators.hankel.options import ActiveOptions, AdmmOptions, SolverOptions

    est = build_estimator("hankel", {"window": 10, "admm": {"rho": 3}})
    assert est.options.admm == AdmmOptions(rho=3.0) and est.options.active == ActiveOptions()
    assert isinstance(est.options, SolverOptions)
    dump = est.params.model_dump(mode="json")
    assert dump["admm"] == {**AdmmOptions().model_dump(mode="json"), "rho": 3.0}
    assert set(dump["active"]) == set(ActiveOptions.model_fields)
    assert HankelEstimator(**dump).params == est.params  # the record rebuilds the estimator
    tight = HankelEstimator(active={"dec_tol": 1e-14, "cg_tol": 1e-10, "cg_tol_max": 1e-10})
    assert tight.options.active.dec_tol == 1e-14 and tight.options.active.max_iter == 400
    with pytest.raises(ValueError, match="active_options"):
        HankelEstimator(active_options=ActiveOptions())  # the Python-only keyword is gone


def test_one_default_per_solver_setting():
    """The ADMM's default iteration limit is what the estimator has always used."""
    from mrisim.estimators.hankel.options import AdmmOptions

    assert AdmmOptions().max_iter == 2000 and AdmmOptions().tol == 1e-6
    assert HankelEstimator().options.admm == AdmmOptions()


def test_one_marker_tracker_gets_rigid_observations_by_default() -> None:
    """One point and three axes: the 12-parameter fit is exactly determined, so the window
    takes the rigid fit's observations; on a slowly swaying head the translation is 13% better."""
    from scipy.spatial.transform import Rotation

    from mrisim.estimators import build_estimator
    from mrisim.tracker.samples import TrackerSample, TrackerSetup

    sigma = np.concatenate([[0.01, 0.01, 0.03], np.full(9, 1.75e-4)])
    setup = TrackerSetup(
        np.array([[0.0], [95.0], [40.0]]),
        np.eye(3),
        0.01,
        1.75e-4,
        0.0125,
        0.0125,
        row_sigma=sigma,
    )
    rng = np.random.default_rng(5)
    t = np.arange(70) * 0.0125
    rot = Rotation.from_rotvec(np.outer(np.sin(2 * np.pi * t), [np.radians(0.2), 0, 0]))
    d = np.outer(np.sin(2 * np.pi * t / 1.3), [0.1, 0.0, 0.05])
    b = setup.observation_matrix
    samples = [
        TrackerSample(
            t[k],
            t[k],
            b @ np.concatenate([rot[k].as_matrix().reshape(9, order="F"), d[k]])
            + rng.normal(size=12) * sigma,
        )
        for k in range(t.size)
    ]
    errors = {}
    for mode in ("auto", "measured"):
        est = build_estimator("hankel", {"window": 20, "observations": mode})
        est.reset(setup)
        assert est._rigid_observations == (mode == "auto")
        err = []
        for k, s in enumerate(samples[:-1]):
            est.update(s)
            if k >= 25:
                err.append(np.linalg.norm(est.predict(t[k + 1]).translation_mm - d[k + 1]))
        errors[mode] = np.mean(err)
    assert errors["auto"] < 0.9 * errors["measured"], errors  # 0.0299 against 0.0345 mm
