"""ADMM for the windowed Hankel nuclear-norm problem, in reduced coordinates.

Splitting in the spirit of Ayazoglu and Sznaier (CDC 2012): the Hankel matrix
``J = Hankel(z)`` and the box variable ``u_k = Q z_k`` (measured samples) are
separate blocks, so that

- the J-step is singular value thresholding (through the Gram matrix of the
  short side, :func:`~mrisim.estimators.hankel.operators.gram_svt`);
- the u-step is clipping to the box;
- the z-step is closed form: ``Hankel^* Hankel`` is diagonal (anti-diagonal
  counts) and ``Q^T Q = I``, so it is a weighted anti-diagonal average of J and
  the back-projected box variable.

The iteration is run in its Douglas-Rachford form: with ``W = J + Lambda/rho``
and ``S = u + mu/rho_u`` (the inputs of the two proximal steps), one
over-relaxed ADMM iteration is a fixed-point map ``(W, S) -> T(W, S)``:

    J = SVT_{1/rho}(W),  u = clip(S, lo, hi),
    z = argmin rho |Hankel(z) - (2J - W)|^2 + rho_u |Q z - (2u - S)|^2,
    W+ = W + alpha (Hankel(z) - J),  S+ = S + alpha (Q z - u).

A fixed point of ``T`` is a KKT point of the window problem, so the solver
stops on the fixed-point residual ``|T(x) - x| / alpha`` (RMS, the primal
residual of the split). The map is accelerated with type-II Anderson
acceleration (memory ``aa_memory``), safeguarded: an extrapolated point is
kept only if its fixed-point residual is no larger than that of the point it
came from; otherwise the plain step is taken and the memory is cleared (see
Zhang, O'Donoghue and Boyd, "Globally convergent type-I Anderson acceleration
for nonsmooth fixed-point iterations", SIAM J. Optim. 2020, for the idea).

Why it is the cold start and the fallback: every step is a proximal map, so
the iteration needs neither smoothness nor a feasible start. It converges
where the Hankel matrix loses rank at the optimum (noise-free low-order data,
where the Newton solvers stop) and from any guess, but slowly (linearly at
best), so the faster solvers take over once a window has been started.
:func:`solve_admm` is its entry in the solver table.

Everything here is in scaled units: the caller divides lengths by the bound
scale, so ``tol = 1e-4`` means a ten-thousandth of eps and ``rho`` is per eps.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mrisim.estimators.hankel.admm_kernels import anderson_admm
from mrisim.estimators.hankel.admm_state import AdmmState
from mrisim.estimators.hankel.kernel_args import kernel_array
from mrisim.estimators.hankel.operators import (
    antidiagonal_counts,
    gram_svt,
    hankel,
    hankel_adjoint,
)
from mrisim.estimators.hankel.options import AdmmOptions, SolverOptions
from mrisim.estimators.hankel.solver import SolverOutcome, WarmStart

__all__ = ["AdmmState", "admm_solve", "initial_state", "solve_admm"]


def solve_admm(
    q: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    start: NDArray[np.float64],
    warm: WarmStart | None,
    options: SolverOptions,
) -> SolverOutcome:
    """The ADMM as a :class:`~mrisim.estimators.hankel.solver.Solver` (``options.admm``).

    It continues from the ADMM iterates of ``warm`` where they fit this
    window, else starts from ``warm.z`` (from ``start`` without a warm state)
    with the cold dual of :func:`initial_state`.
    """
    opts = options.admm
    if warm is not None and warm.admm is not None and warm.admm.s.shape == lo.shape:
        state = warm.admm
    else:
        z0 = warm.z if warm is not None else start
        state = initial_state(z0, q, lo.shape[1], opts.rho, opts.box_ratio)
    state, iterations, converged = admm_solve(q, lo, hi, state, opts)
    return SolverOutcome(z=state.z, iterations=iterations, converged=converged, admm=state)


def initial_state(
    z0: NDArray[np.float64],
    q: NDArray[np.float64],
    n_meas: int,
    rho: float,
    box_ratio: float,
) -> AdmmState:
    """Cold start from a trajectory guess: J = Hankel(z0), Lambda = U V^T of it.

    ``U V^T`` is the nuclear norm's gradient at ``Hankel(z0)``, a good guess of
    the optimal dual; the box dual then balances it on the measured samples.
    """
    h = hankel(z0)
    mat = h.reshape(-1, h.shape[-1])
    lam_, v = np.linalg.eigh(mat.T @ mat)
    s = np.sqrt(np.maximum(lam_, 0.0))
    keep = s > 1e-12 * max(s.max(), 1e-300)
    lam = ((mat @ v[:, keep]) / s[keep]) @ v[:, keep].T
    lam = lam.reshape(h.shape)
    grad = hankel_adjoint(lam, z0.shape[1])
    mu = -(q @ grad[:, :n_meas])
    u = q @ z0[:, :n_meas]
    return AdmmState(z=z0.copy(), w=h + lam / rho, s=u + mu / (box_ratio * rho), rho=rho)


class _Map:
    """The over-relaxed ADMM iteration as a fixed-point map on ``x = (vec W, vec S)``."""

    def __init__(self, q, lo, hi, shape_w, n_samples, rho, ratio, alpha):
        self.q, self.lo, self.hi = q, lo, hi
        self.shape_w = shape_w
        self.n_w = int(np.prod(shape_w))
        self.n_samples = n_samples
        self.n_meas = lo.shape[1]
        self.alpha = alpha
        self.set_rho(rho, ratio)

    def set_rho(self, rho: float, ratio: float) -> None:
        self.rho, self.rho_u = rho, ratio * rho
        den = rho * antidiagonal_counts(self.n_samples)
        den[: self.n_meas] += self.rho_u
        self.den = den

    def split(self, x):
        return x[: self.n_w].reshape(self.shape_w), x[self.n_w :].reshape(self.lo.shape)

    def __call__(self, x):
        """``T(x)`` and the trajectory ``z`` of that step."""
        w, s = self.split(x)
        j, _ = gram_svt(w, 1.0 / self.rho)
        u = np.clip(s, self.lo, self.hi)
        num = hankel_adjoint(self.rho * (2.0 * j - w), self.n_samples)
        num[:, : self.n_meas] += self.q.T @ (self.rho_u * (2.0 * u - s))
        z = num / self.den
        dw = hankel(z) - j
        ds = self.q @ z[:, : self.n_meas] - u
        return np.concatenate([(w + self.alpha * dw).ravel(), (s + self.alpha * ds).ravel()]), z


def _anderson_point(f, g, dfs, dgs):
    """Type-II Anderson extrapolation ``f - dF gamma``, ``gamma = argmin |g - dG gamma|``."""
    dg = np.stack(dgs, axis=1)
    gram = dg.T @ dg
    reg = 1e-10 * np.trace(gram) + 1e-300
    gamma = np.linalg.solve(gram + reg * np.eye(gram.shape[0]), dg.T @ g)
    return f - np.stack(dfs, axis=1) @ gamma


def admm_solve(
    q: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    state: AdmmState,
    options: AdmmOptions,
    *,
    compiled: bool = True,
) -> tuple[AdmmState, int, bool]:
    """Run the (Anderson-accelerated) ADMM from ``state``.

    Parameters
    ----------
    q : ndarray, shape (m, k)
        Orthonormal observation basis.
    lo, hi : ndarray, shape (m, n_meas)
        Box bounds of ``Q z_k`` for the measured samples (scaled; +-inf where
        an entry is missing).
    state : AdmmState
        Start (cold or warm).
    options : AdmmOptions
        Settings.
    compiled : bool
        Use the numba kernel (:mod:`~mrisim.estimators.hankel.admm_kernels`); the
        numpy implementation here is the reference, and also runs when the
        penalty adapts (``options.adapt_every > 0``).

    Returns
    -------
    state : AdmmState
        Final iterates.
    iterations : int
        Evaluations of the fixed-point map.
    converged : bool
        Whether the residual fell below ``options.tol``.
    """
    rho = float(state.rho)
    ratio = options.box_ratio
    alpha = options.relax
    n_samples = state.z.shape[1]
    fmap = _Map(q, lo, hi, state.w.shape, n_samples, rho, ratio, alpha)
    x = np.concatenate([state.w.ravel(), state.s.ravel()])
    scale = alpha * np.sqrt(x.size)  # residual |T(x) - x| / alpha, RMS
    if compiled and not options.adapt_every:
        k, r, c = state.w.shape
        x, z, it, conv = anderson_admm(
            kernel_array(x),
            kernel_array(q),
            kernel_array(lo),
            kernel_array(hi),
            kernel_array(fmap.den),
            k,
            r,
            c,
            fmap.rho,
            fmap.rho_u,
            alpha,
            options.tol * scale,
            options.max_iter,
            options.aa_memory,
        )
        w, s = fmap.split(x)
        return AdmmState(z=z, w=w, s=s, rho=rho), int(it), bool(conv)
    f, z = fmap(x)
    g = f - x
    gnorm = np.linalg.norm(g)
    it = 1
    dfs: list[NDArray[np.float64]] = []
    dgs: list[NDArray[np.float64]] = []
    converged = gnorm <= options.tol * scale
    while not converged and it < options.max_iter:
        x_new = f
        f_new, z_new = None, None
        if options.aa_memory and dgs:
            x_aa = _anderson_point(f, g, dfs, dgs)
            f_aa, z_aa = fmap(x_aa)
            it += 1
            if np.linalg.norm(f_aa - x_aa) <= gnorm:
                x_new, f_new, z_new = x_aa, f_aa, z_aa
            else:
                dfs.clear()
                dgs.clear()
        if f_new is None:
            f_new, z_new = fmap(x_new)
            it += 1
        g_new = f_new - x_new
        if options.aa_memory:
            dfs.append(f_new - f)
            dgs.append(g_new - g)
            if len(dgs) > options.aa_memory:
                dfs.pop(0)
                dgs.pop(0)
        x, f, g, z = x_new, f_new, g_new, z_new
        gnorm = np.linalg.norm(g)
        converged = gnorm <= options.tol * scale
        if options.adapt_every and it % options.adapt_every == 0 and it <= options.adapt_until:
            rho = _balanced_rho(fmap, x, f, z, ratio, rho)
            if rho != fmap.rho:
                x = _repenalise(fmap, x, rho, ratio)
                f, z = fmap(x)
                g = f - x
                gnorm = np.linalg.norm(g)
                dfs.clear()
                dgs.clear()
    w, s = fmap.split(x)
    return AdmmState(z=z, w=w.copy(), s=s.copy(), rho=fmap.rho), it, bool(converged)


def _balanced_rho(fmap: _Map, x, f, z, ratio: float, rho: float) -> float:
    """Residual balancing: double or halve rho when primal and dual residuals differ 10x."""
    w, s = fmap.split(x)
    w1, s1 = fmap.split(f)
    r_prim = np.linalg.norm(f - x) / fmap.alpha
    # Dual residual: change of the split variables, mapped back to z.
    j0, _ = gram_svt(w, 1.0 / rho)
    j1, _ = gram_svt(w1, 1.0 / rho)
    dz = hankel_adjoint(j1 - j0, fmap.n_samples)
    u0, u1 = np.clip(s, fmap.lo, fmap.hi), np.clip(s1, fmap.lo, fmap.hi)
    dz[:, : fmap.n_meas] += ratio * (fmap.q.T @ (u1 - u0))
    r_dual = np.linalg.norm(dz)
    if r_prim > 10.0 * r_dual:
        return rho * 2.0
    if r_dual > 10.0 * r_prim:
        return rho / 2.0
    return rho


def _repenalise(fmap: _Map, x, rho_new: float, ratio: float):
    """The point with the same split variables and duals under a new penalty."""
    w, s = fmap.split(x)
    j, _ = gram_svt(w, 1.0 / fmap.rho)
    u = np.clip(s, fmap.lo, fmap.hi)
    w_new = j + (fmap.rho / rho_new) * (w - j)
    s_new = u + (fmap.rho / rho_new) * (s - u)
    fmap.set_rho(rho_new, ratio)
    return np.concatenate([w_new.ravel(), s_new.ravel()])
