"""The Hankel window solver against independent references (numpy SVD, cvxpy, exact systems)."""

from __future__ import annotations

import subprocess
import sys
from typing import get_args

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from mrisim.estimators.hankel import feasible_bounds, solve_window
from mrisim.estimators.hankel.admm import admm_solve, initial_state
from mrisim.estimators.hankel.operators import (
    gram_svt,
    hankel,
    hankel_adjoint,
    reduce_observation,
)
from mrisim.estimators.hankel.options import AdmmOptions, SolverOptions
from mrisim.estimators.hankel.params import SOLVER_NAMES, HankelParams
from mrisim.estimators.hankel.reference import cvxpy_window
from mrisim.estimators.hankel.window import FALLBACK, SOLVERS
from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import rotation_angle_deg
from mrisim.tracker.model import TrackerConfig, simulate_tracking
from mrisim.tracker.samples import observation_matrix


class RandomSmoothMotion:
    """Test-local trajectory: random rotation axis/rates and translations (sinusoids)."""

    def __init__(self, rng: np.random.Generator, *, rot_deg: float = 4.0, tx_mm: float = 3.0):
        self.r0 = Rotation.random(random_state=rng.integers(1 << 31)).as_rotvec() * 0.05
        self.freq_hz = rng.uniform(0.5, 3.0, 6)
        self.phase = rng.uniform(0, 2 * np.pi, 6)
        self.rot_rad = np.deg2rad(rot_deg)
        self.tx_mm = tx_mm

    def rotations_translations(self, t_s):
        t = np.asarray(t_s, dtype=np.float64)[:, None]
        w = np.sin(2 * np.pi * self.freq_hz * t + self.phase)
        rot = Rotation.from_rotvec(self.r0 + self.rot_rad * w[:, :3]).as_matrix()
        return rot, self.tx_mm * w[:, 3:]


def _hankel_textbook(z: np.ndarray) -> np.ndarray:
    """Block Hankel matrix built entry by entry (reference for the index tricks)."""
    k, n = z.shape
    r = (n + 1) // 2
    c = n - r + 1
    out = np.zeros((k * r, c))
    for i in range(r):
        for j in range(c):
            out[i * k : (i + 1) * k, j] = z[:, i + j]
    return out


def test_hankel_matches_textbook_and_adjoint():
    rng = np.random.default_rng(0)
    z = rng.standard_normal((3, 9))
    h = hankel(z)
    s_ref = np.linalg.svd(_hankel_textbook(z), compute_uv=False)
    np.testing.assert_allclose(np.linalg.svd(h.reshape(-1, h.shape[-1]), compute_uv=False), s_ref)
    m = rng.standard_normal(h.shape)
    assert np.isclose(np.sum(h * m), np.sum(z * hankel_adjoint(m, 9)))


@pytest.mark.parametrize("shape", [(30, 7), (5, 12)])
def test_gram_svt_matches_svd(shape):
    rng = np.random.default_rng(1)
    a = rng.standard_normal(shape)
    u, s, vt = np.linalg.svd(a, full_matrices=False)
    ref = u @ np.diag(np.maximum(s - 1.5, 0)) @ vt
    out, nuc = gram_svt(a.reshape(1, *shape), 1.5)
    np.testing.assert_allclose(out.reshape(shape), ref, atol=1e-10)
    assert np.isclose(nuc, np.maximum(s - 1.5, 0).sum())


def test_feasible_bounds_make_each_sample_feasible_and_only_as_needed():
    rng = np.random.default_rng(2)
    b = observation_matrix(rng.normal(0, 50, (3, 4)), np.eye(3)[:, :2])
    y = rng.normal(0, 1.0, (6, 18)) + (b @ rng.normal(0, 1, 12))[None]
    y[2, 5] = np.nan
    e = feasible_bounds(y, b, 0.1)
    for t in range(6):
        ok = np.isfinite(y[t])
        # Chebyshev LP: min s s.t. |y - B x| <= s (independent of the LS rule).
        n = b.shape[1]
        a_ub = np.block([[b[ok], -np.ones((ok.sum(), 1))], [-b[ok], -np.ones((ok.sum(), 1))]])
        b_ub = np.concatenate([y[t, ok], -y[t, ok]])
        cheb = linprog(np.r_[np.zeros(n), 1.0], A_ub=a_ub, b_ub=b_ub, bounds=(None, None))
        assert e[t, ok].min() >= max(0.1, cheb.fun) - 1e-9
        assert np.all(np.isinf(e[t, ~ok]))
    loose = feasible_bounds(y, b, 100.0)
    assert np.all(loose[np.isfinite(y)] == 100.0)


def test_fill_gives_a_partial_sample_the_bound_of_its_completed_sample():
    """The bound of a sample with a missing entry is that of the sample completed by ``fill``.

    Reference: the rule applied by hand, the completed sample's least-squares
    residual (``numpy.linalg.lstsq``) scaled by its largest ratio to eps.
    """
    rng = np.random.default_rng(5)
    b = observation_matrix(rng.normal(0, 50, (3, 4)), np.eye(3)[:, :2])
    y = rng.normal(0, 0.1, (4, 18)) + (b @ rng.normal(0, 1, 12))[None]
    fill = y + rng.normal(0, 0.05, y.shape)  # what a rigid fit would put there
    y[1, 5] = np.nan
    y[3, [2, 9]] = np.nan
    e = feasible_bounds(y, b, 0.1, fill=fill)
    for t in range(4):  # samples 1 and 3 are partial, 0 and 2 complete
        completed = np.where(np.isfinite(y[t]), y[t], fill[t])
        x = np.linalg.lstsq(b, completed, rcond=None)[0]
        ok = np.isfinite(y[t])
        need = max(1.0, np.abs(completed - b @ x)[ok].max() / 0.1 * (1 + 1e-9))
        assert np.allclose(e[t, ok], 0.1 * need, rtol=1e-12)
        assert np.all(np.isinf(e[t, ~ok]))
    # Complete samples are untouched by the fill: the paper's problem where it is defined.
    # Equal to rounding, not bit for bit: the fill makes every sample complete, so their fits
    # are one least-squares call with four right-hand sides instead of two, and OpenBLAS
    # (0.3.31, numpy 2.4) rounds a column differently with a different number beside it.
    plain = feasible_bounds(y, b, 0.1)
    np.testing.assert_allclose(e[[0, 2]], plain[[0, 2]], rtol=1e-12)
    # Without the fill a partial sample's box is smaller than with it (fewer residual dof).
    assert plain[1, np.isfinite(y[1])].max() <= e[1, np.isfinite(y[1])].max() + 1e-12


def test_empty_samples_start_between_their_neighbours():
    """An all-NaN sample is free; the window still solves, and the result stays finite."""
    y, b, sigma = _tracker_window(7, 10, nan_entries=0)
    y[4:7] = np.nan
    res = solve_window(y, b, sigma, 1)
    assert np.all(np.isfinite(res.x))
    assert res.converged


def _tracker_window(seed: int, w: int, *, nan_entries: int = 3):
    rng = np.random.default_rng(seed)
    setup, samples = simulate_tracking(RandomSmoothMotion(rng), TrackerConfig(), 0.4, rng)
    y = np.array([s.y for s in samples[20 : 20 + w + 1]])
    idx = rng.choice(y.size, nan_entries, replace=False)
    y.flat[idx] = np.nan
    return y, setup.observation_matrix, setup.noise_sigma


@pytest.mark.parametrize(("seed", "solver"), [(3, "active"), (4, "active"), (3, "admm")])
def test_tracker_window_matches_cvxpy(seed, solver):
    w = 6
    y, b, sigma = _tracker_window(seed, w)
    eps = feasible_bounds(y, b, sigma)
    x_ref, obj_ref = cvxpy_window(y, b, eps, 1)
    # Judge convergence by the prediction, not the flag.
    res = solve_window(
        y, b, sigma, 1, options=AdmmOptions(tol=1e-7, max_iter=100_000), solver=solver
    )
    assert res.method == solver
    np.testing.assert_allclose(res.eps, eps)
    assert abs(res.objective - obj_ref) <= 1e-4 * obj_ref
    for col in (w, w + 1):  # denoised newest sample and the prediction
        p, q = Pose.from_state_vector(res.x[:, col]), Pose.from_state_vector(x_ref[:, col])
        assert rotation_angle_deg(p.rotation, q.rotation) < 0.01
        assert np.abs(p.translation_mm - q.translation_mm).max() < 0.01
    ok = np.isfinite(y)
    viol = np.abs(b @ res.x[:, : w + 1] - y.T).T - eps
    assert viol[ok].max() <= 1e-6 * np.abs(y[ok]).max()


def test_identity_window_matches_cvxpy():
    """Problem (6) of the paper (B = identity), w = 20, with missing entries."""
    rng = np.random.default_rng(5)
    w = 20
    t = np.arange(w + 1)
    y = np.stack([np.sin(0.4 * t), np.cos(0.25 * t) + 0.3 * np.sin(1.1 * t)], axis=1)
    y += rng.normal(0, 0.05, y.shape)
    y[[3, 11], [0, 1]] = np.nan
    x_ref, obj_ref = cvxpy_window(y, np.eye(2), 0.05, 2)
    res = solve_window(y, np.eye(2), 0.05, 2, options=AdmmOptions(tol=1e-7, max_iter=100_000))
    assert res.x.shape == (2, w + 3)
    assert abs(res.objective - obj_ref) <= 1e-4 * obj_ref
    np.testing.assert_allclose(res.x[:, -2:], x_ref[:, -2:], atol=1e-3 * 0.05 * 20)


def test_noise_free_low_order_system_is_predicted_exactly_identity():
    w = 20
    t = np.arange(w + 2, dtype=np.float64)
    sig = np.stack([np.sin(0.3 * t) + 0.5 * np.cos(0.7 * t + 1), 0.8**t + np.sin(0.3 * t + 2)], 1)
    res = solve_window(sig[: w + 1], np.eye(2), 1e-9, 1, options=AdmmOptions(max_iter=100_000))
    np.testing.assert_allclose(res.x[:, -1], sig[-1], atol=1e-6)
    # the optimum's Hankel matrix is rank deficient (order 4 < 11 columns): the
    # nuclear norm is not smooth there, and the active-set solver hands over
    assert res.method == "admm"


class _UniformRotation:
    """Rotation at constant rate about a fixed axis plus a sinusoidal shift: order <= 5."""

    def rotations_translations(self, t_s):
        t = np.asarray(t_s, dtype=np.float64)
        axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
        rot = Rotation.from_rotvec(np.outer(2.0 * t, axis)).as_matrix()
        d = np.stack([2 * np.sin(3 * t), np.cos(3 * t), 0.5 * np.sin(3 * t + 1)], 1)
        return rot, d


def test_noise_free_rigid_motion_is_predicted_exactly():
    cfg = TrackerConfig(sigma_points_mm=0.0, sigma_vectors=0.0, reference="geometry")
    setup, samples = simulate_tracking(_UniformRotation(), cfg, 0.2, np.random.default_rng(6))
    w = 12
    y = np.array([s.y for s in samples[: w + 1]])
    res = solve_window(y, setup.observation_matrix, 1e-9, 1, options=AdmmOptions(max_iter=100_000))
    rot, d = _UniformRotation().rotations_translations(np.array([samples[w + 1].t_s]))
    pose = Pose.from_state_vector(res.x[:, -1])
    # The nuclear norm is a rank heuristic: here its optimum (same at tol 1e-6 and 1e-8)
    # is 5e-6 mm from the exact continuation, dominated by the static singular value.
    assert rotation_angle_deg(pose.rotation, rot[0]) < 1e-5
    np.testing.assert_allclose(pose.translation_mm, d[0], atol=1e-5)


@pytest.mark.parametrize("solver", ["active", "admm"])
def test_warm_start_reaches_the_same_optimum(solver):
    rng = np.random.default_rng(7)
    setup, samples = simulate_tracking(RandomSmoothMotion(rng), TrackerConfig(), 0.3, rng)
    b, sigma = setup.observation_matrix, setup.noise_sigma
    y = np.array([s.y for s in samples])
    w = 8
    kw = {"options": AdmmOptions(tol=1e-8, max_iter=100_000), "solver": solver}
    first = solve_window(y[10 : 10 + w + 1], b, sigma, 1, **kw)
    cold = solve_window(y[11 : 12 + w], b, sigma, 1, **kw)
    warm = solve_window(y[11 : 12 + w], b, sigma, 1, warm=first.warm.shifted(1), **kw)
    assert warm.converged and cold.converged
    assert warm.method == cold.method == solver
    np.testing.assert_allclose(warm.x, cold.x, atol=1e-3)
    assert abs(warm.objective - cold.objective) <= 1e-6 * cold.objective


def _admm_window(seed: int):
    """A tracker window (w = 8) as the ADMM sees it: ``q``, ``lo``, ``hi`` and a cold start.

    Lengths in units of 0.1 (about one bound); the start is the samples' least-squares
    fits, the last one repeated for the prediction.
    """
    y, b, sigma = _tracker_window(seed, 8)
    eps = feasible_bounds(y, b, sigma) / 0.1
    red = reduce_observation(b)
    ys = np.where(np.isfinite(y), y, 0.0) / 0.1
    lo = np.where(np.isfinite(y), ys - eps, -np.inf).T
    hi = np.where(np.isfinite(y), ys + eps, np.inf).T
    z0 = np.linalg.lstsq(red.q, ys.T, rcond=None)[0]
    z0 = np.concatenate([z0, z0[:, -1:]], axis=1)
    return red.q, lo, hi, z0, y.shape[0]


@pytest.mark.parametrize(
    ("seed", "memory", "rel_tol"),
    [(8, 10, 1e-9), (8, 1, 1e-9), (20, 2, 1e-6)],
)
def test_compiled_kernel_takes_the_numpy_reference_path_step_for_step(seed, memory, rel_tol):
    """The numba kernel and the numpy implementation make the same iterates, to rounding.

    A fixed budget of map evaluations (a tolerance no iterate meets), with Anderson
    steps both taken and rejected; with memory 1 (window 8) and 2 (window 20) the
    memory fills and wraps around. The budget is short on purpose: the two paths round
    apart (their BLAS calls differ), and once a safeguard decision flips, the iterates
    part (window 8: 1e-10 apart after 300 evaluations, 5 after 1000). Where the memory
    fills, its least-squares systems are near singular (regularised at 1e-10 of their
    trace) and amplify the rounding: window 20 ends 2.5e-5 apart (2e-8 of the largest
    entry), one less memory slot 0.5 apart.
    """
    q, lo, hi, z0, n_meas = _admm_window(seed)
    opts = AdmmOptions(tol=1e-300, max_iter=200, aa_memory=memory)
    start = initial_state(z0, q, n_meas, opts.rho, opts.box_ratio)
    fast, it_fast, ok_fast = admm_solve(q, lo, hi, start, opts)
    slow, it_slow, ok_slow = admm_solve(q, lo, hi, start, opts, compiled=False)
    assert it_fast == it_slow >= opts.max_iter and not ok_fast and not ok_slow
    atol = rel_tol * np.abs(slow.z).max()
    for a, b in ((fast.z, slow.z), (fast.w, slow.w), (fast.s, slow.s)):
        np.testing.assert_allclose(a, b, rtol=0, atol=atol)


def test_compiled_kernel_and_numpy_reference_path_converge_to_the_same_solution():
    """Both paths meet tol 1e-9, and their predictions agree.

    Whether the safeguarded Anderson ADMM meets so tight a tolerance within a budget
    depends on rounding on many windows (window 8: 4 of 15 starts perturbed by 1e-15
    times their values stall at a residual of 2e-3 for 100 000 evaluations; numpy 2.4's
    BLAS made the compiled path one of them). Window 16 converged from each of 30 such
    starts, within 15 400 evaluations (4 700 typically), on the compiled path.
    """
    q, lo, hi, z0, n_meas = _admm_window(16)
    opts = AdmmOptions(tol=1e-9, max_iter=100_000)
    start = initial_state(z0, q, n_meas, opts.rho, opts.box_ratio)
    fast, it_fast, ok_fast = admm_solve(q, lo, hi, start, opts)
    slow, it_slow, ok_slow = admm_solve(q, lo, hi, start, opts, compiled=False)
    assert ok_fast and ok_slow
    np.testing.assert_allclose(fast.z[:, -2:], slow.z[:, -2:], atol=1e-4)


def test_bad_inputs_raise_value_error():
    b = np.eye(3)
    with pytest.raises(ValueError, match="horizon"):
        solve_window(np.zeros((4, 3)), b, 0.1, -1)
    with pytest.raises(ValueError, match="do not match"):
        solve_window(np.zeros((4, 2)), b, 0.1, 1)
    with pytest.raises(ValueError, match="eps"):
        solve_window(np.zeros((4, 3)), b, 0.0, 1)
    with pytest.raises(ValueError, match="full column rank"):
        solve_window(np.zeros((4, 3)), np.ones((3, 2)), 0.1, 1)


def test_the_solver_table_the_solver_names_and_the_options_agree():
    assert tuple(SOLVERS) == SOLVER_NAMES and FALLBACK in SOLVERS
    assert get_args(HankelParams.model_fields["solver"].annotation) == SOLVER_NAMES
    # one options model per solver, under the solver's name, here and in the parameters
    assert tuple(SolverOptions.model_fields) == SOLVER_NAMES
    for name in SOLVER_NAMES:
        model = SolverOptions.model_fields[name].annotation
        assert HankelParams.model_fields[name].annotation is model
        assert HankelParams().solver_options == SolverOptions()


def test_options_in_any_form_reach_the_solver_alike():
    y, b, sigma = _tracker_window(3, 6)
    tight = AdmmOptions(tol=1e-7, max_iter=5000)
    forms = [tight, {"admm": {"tol": 1e-7, "max_iter": 5000}}, SolverOptions(admm=tight)]
    results = [solve_window(y, b, sigma, 1, solver="admm", options=o) for o in forms]
    for res in results[1:]:
        np.testing.assert_array_equal(res.x, results[0].x)
        assert res.iterations == results[0].iterations
    assert results[0].iterations > solve_window(y, b, sigma, 1, solver="admm").iterations
    with pytest.raises(TypeError, match="options"):
        solve_window(y, b, sigma, 1, options=3)
    with pytest.raises(ValueError, match="tol"):
        solve_window(y, b, sigma, 1, options={"admm": {"tol": -1.0}})


def test_parameters_and_options_import_without_the_solvers():
    code = (
        "import sys, mrisim.estimators.hankel.params, mrisim.estimators.hankel.options;"
        "light = ('mrisim.estimators.hankel', 'mrisim.estimators.hankel.params',"
        " 'mrisim.estimators.hankel.options');"
        "print(' '.join(m for m in sys.modules if m == 'numba'"
        " or (m.startswith('mrisim.estimators.hankel') and m not in light)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
