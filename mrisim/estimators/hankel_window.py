"""One window of the Hankel estimator: bounds, scaling, solve, back to x.

:func:`solve_window` is the public entry point (re-exported by
``mrisim.estimators.hankel``). It takes the measured samples of the window,
adds ``horizon`` free samples after them, minimises the nuclear norm of the
block-Hankel matrix of ``B x`` subject to the box on the measured samples, and
returns the whole trajectory ``x``.

Feasibility: with eps near the noise sigma the box of one sample is often empty
(``B x`` lives in a 12-dimensional subspace, the noise does not). With
``feasible=True`` (the default) each sample's bound is enlarged to
``eps_t = max(eps, |y_t - B x_ls,t|_inf)`` where ``x_ls,t`` is the sample's
least-squares fit, which makes ``x_ls,t`` feasible. The bound is enlarged only
for the samples that need it and only as far as their own fit requires, so the
problem stays the paper's wherever the paper's problem is well defined.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_triangular

from mrisim.estimators.hankel_admm import AdmmOptions, AdmmState, admm_solve, initial_state
from mrisim.estimators.hankel_ops import hankel, nuclear_norm, reduce_observation
from mrisim.estimators.hankel_smooth import ipm_solve

SOLVERS = ("admm", "ipm")

__all__ = ["WindowResult", "WarmStart", "solve_window", "feasible_bounds", "sample_fits"]


@dataclass(frozen=True)
class WarmStart:
    """What the next window needs from this one (reduced, scaled coordinates).

    Attributes
    ----------
    admm : AdmmState
        ADMM iterates aligned with the window they came from.
    scale : float
        Length scale the iterates are expressed in (lengths were divided by it).
    """

    admm: AdmmState
    scale: float

    def shifted(self, n: int = 1) -> WarmStart:
        """The state for a window ``n`` samples later (same w and horizon)."""
        return WarmStart(admm=self.admm.shifted(n), scale=self.scale)

    @property
    def n_samples(self) -> int:
        """Window length L the state belongs to."""
        return int(self.admm.z.shape[1])

    @property
    def n_measured(self) -> int:
        """Number of measured samples the state belongs to."""
        return int(self.admm.s.shape[1])


@dataclass(frozen=True)
class WindowResult:
    """Solution of one window.

    Attributes
    ----------
    x : ndarray, shape (n_x, L)
        Estimated states of the ``n_meas`` measured samples then the
        ``horizon`` future ones (12 x L for the tracker's B; m x L when B is the
        identity).
    objective : float
        Nuclear norm of the block-Hankel matrix of ``B x``.
    iterations : int
        Solver iterations.
    converged : bool
        Whether the solver met its tolerance.
    warm : WarmStart
        State for warm-starting; call ``warm.shifted(1)`` for the next window.
    eps : ndarray, shape (n_meas, m)
        The bounds actually used (after the feasibility rule).
    """

    x: NDArray[np.float64]
    objective: float
    iterations: int
    converged: bool
    warm: WarmStart
    eps: NDArray[np.float64]


def sample_fits(y: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Least-squares state of each sample over its measured rows, shape (n_x, n).

    Rows of ``y`` (n, m) are samples; NaN entries are left out. A sample with
    too few measured rows gets the minimum-norm solution (zeros when none).
    """
    n = y.shape[0]
    out = np.zeros((b.shape[1], n))
    ok = np.isfinite(y)
    full = ok.all(axis=1)
    if full.any():
        out[:, full] = np.linalg.lstsq(b, y[full].T, rcond=None)[0]
    for t in np.flatnonzero(~full):
        rows = ok[t]
        if rows.any():
            out[:, t] = np.linalg.lstsq(b[rows], y[t, rows], rcond=None)[0]
    return out


def feasible_bounds(y: ArrayLike, b: ArrayLike, eps: ArrayLike) -> NDArray[np.float64]:
    """Per-sample bounds ``eps_t = max(eps, |y_t - B x_ls,t|_inf)``, shape (n, m).

    Parameters
    ----------
    y : array_like, shape (n, m)
        Measured samples (NaN = missing).
    b : array_like, shape (m, n_x)
        Observation matrix.
    eps : array_like
        Requested bound, broadcastable to (n, m) (e.g. a scalar or per-row).

    Returns
    -------
    ndarray, shape (n, m)
        The requested bound, raised on a sample where its least-squares fit
        would violate it, by just enough (times 1 + 1e-9) that the fit is
        feasible. Entries where ``y`` is NaN are +inf.
    """
    y = np.asarray(y, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    e = np.broadcast_to(np.asarray(eps, dtype=np.float64), y.shape).copy()
    resid = np.abs(y - (b @ sample_fits(y, b)).T)
    resid = np.where(np.isfinite(resid), resid, 0.0)
    # Scale-aware: the ratio to eps matters when eps differs per row.
    need = np.max(resid / e, axis=1, keepdims=True) * (1.0 + 1e-9)
    e = e * np.maximum(need, 1.0)
    e[~np.isfinite(y)] = np.inf
    return e


def _check_inputs(
    y: ArrayLike, b: ArrayLike, eps: ArrayLike, horizon: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    y = np.asarray(y, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if y.ndim != 2 or b.ndim != 2 or y.shape[1] != b.shape[0]:
        raise ValueError(f"y {y.shape} and B {b.shape} do not match: need y (n, m), B (m, n_x)")
    if not (isinstance(horizon, int | np.integer) and horizon >= 0):
        raise ValueError(f"horizon must be an integer >= 0, got {horizon!r}")
    if y.shape[0] + horizon < 2:
        raise ValueError("the window needs at least 2 samples")
    e = np.broadcast_to(np.asarray(eps, dtype=np.float64), y.shape)
    if not np.all(e[np.isfinite(y)] > 0):
        raise ValueError("eps must be positive")
    return y, b, e


def solve_window(
    y: ArrayLike,
    b: ArrayLike,
    eps: ArrayLike,
    horizon: int = 1,
    *,
    warm: WarmStart | None = None,
    max_iter: int = 5000,
    tol: float = 1e-6,
    feasible: bool = True,
    options: AdmmOptions | None = None,
    solver: str = "admm",
) -> WindowResult:
    """Minimise the Hankel nuclear norm of ``B x`` over one window.

    Parameters
    ----------
    y : array_like, shape (n_meas, m)
        Measured samples, oldest first; NaN entries are unconstrained.
    b : array_like, shape (m, n_x)
        Observation matrix (full column rank); the identity gives the paper's
        problem (6).
    eps : array_like
        Box half-width, broadcastable to (n_meas, m), in the units of ``y``.
    horizon : int
        Number of free samples after the measured ones (h).
    warm : WarmStart, optional
        State of a previous window already aligned with this one
        (``result.warm.shifted(1)`` for the next sample). Ignored if its shape
        does not match.
    max_iter : int
        Iteration limit.
    tol : float
        Tolerance on the RMS fixed-point residual of the ADMM (the primal
        residual of its splits), in units of the median bound. The default
        ``1e-6`` put warm-started predictions within 0.01 deg and 0.01 mm of
        the optimum on a tracked nod (w = 30); ``1e-5`` gave 0.02 deg.
    feasible : bool
        Apply the per-sample bound rule of :func:`feasible_bounds`. Without it
        an infeasible box makes the solver run to ``max_iter`` (the result is
        still finite).
    options : AdmmOptions, optional
        Penalty schedule and relaxation; ``max_iter`` and ``tol`` override
        its fields.
    solver : str
        ``"admm"`` (the default, :mod:`~mrisim.estimators.hankel_admm`) or
        ``"ipm"``: the primal-dual interior point with the exact nuclear-norm
        Hessian (:mod:`~mrisim.estimators.hankel_smooth`), which converges to
        its own fixed tolerance (``tol`` and ``max_iter`` are the ADMM's),
        always from the fits; if it fails it hands over to the ADMM (from
        ``warm`` when given). Dense Newton steps: accurate, but 2-6x slower than the ADMM
        warm-started at w = 30-100 (comparable at w = 10).

    Returns
    -------
    WindowResult
    """
    y, b, e = _check_inputs(y, b, eps, horizon)
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if feasible:
        e = feasible_bounds(y, b, e)
    else:
        e = np.where(np.isfinite(y), e, np.inf)
    opts = AdmmOptions() if options is None else options
    opts = AdmmOptions(**{**opts.__dict__, "max_iter": int(max_iter), "tol": float(tol)})
    red = reduce_observation(b)
    n_meas = y.shape[0]
    n_samples = n_meas + horizon
    finite_e = e[np.isfinite(e)]
    scale = float(np.median(finite_e)) if finite_e.size else 1.0
    # Near-equality boxes (noise-free data): solve in units of 1e-4 of the data instead.
    y_rms = float(np.sqrt(np.nanmean(y**2))) if np.isfinite(y).any() else 0.0
    scale = max(scale, 1e-4 * y_rms) if y_rms > 0 else scale
    ys = np.where(np.isfinite(y), y, 0.0) / scale
    lo = np.where(np.isfinite(y), ys - e / scale, -np.inf).T
    hi = np.where(np.isfinite(y), ys + e / scale, np.inf).T
    if (
        warm is not None
        and warm.n_samples == n_samples
        and warm.n_measured == n_meas
        and warm.admm.z.shape[0] == red.q.shape[1]
        and warm.admm.s.shape[0] == red.q.shape[0]
    ):
        state = warm.admm.rescaled(warm.scale / scale)
    else:
        state = initial_state(
            _initial_z(y, red.q, horizon) / scale, red.q, n_meas, opts.rho, opts.box_ratio
        )
    iterations = 0
    converged = False
    if solver == "ipm":
        # Cold start from the fits: a shifted optimum sits on the boundary, which
        # made the interior point slower (23 iterations instead of 18 at w = 30).
        z_ipm, iterations, converged = ipm_solve(
            red.q, lo, hi, _initial_z(y, red.q, horizon) / scale
        )
        if converged and np.all(np.isfinite(z_ipm)):
            state = initial_state(z_ipm, red.q, n_meas, opts.rho, opts.box_ratio)
    if not converged:
        state, it_admm, converged = admm_solve(red.q, lo, hi, state, opts)
        iterations += it_admm
    z = state.z * scale
    if not np.all(np.isfinite(z)):  # never hand back NaN: fall back to the fits
        z = _initial_z(y, red.q, horizon)
        converged = False
    x = z if red.identity else solve_triangular(red.r, z, lower=False)
    objective = nuclear_norm(hankel(z))
    return WindowResult(
        x=x,
        objective=objective,
        iterations=iterations,
        converged=converged,
        warm=WarmStart(admm=state, scale=scale),
        eps=e,
    )


def _initial_z(y: NDArray[np.float64], q: NDArray[np.float64], horizon: int) -> NDArray[np.float64]:
    """Per-sample least-squares fits in reduced coordinates; the future repeats the last."""
    z = sample_fits(y, q)
    return np.concatenate([z, np.repeat(z[:, -1:], horizon, axis=1)], axis=1)
