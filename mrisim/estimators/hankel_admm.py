"""ADMM for the windowed Hankel nuclear-norm problem, in reduced coordinates.

Splitting in the spirit of Ayazoglu and Sznaier (CDC 2012): the Hankel matrix
``J = Hankel(z)`` and the box variable ``u_k = Q z_k`` (measured samples) are
separate blocks, so that

- the J-step is singular value thresholding (through the Gram matrix of the
  short side, :func:`~mrisim.estimators.hankel_ops.gram_svt`);
- the u-step is clipping to the box;
- the z-step is closed form: ``Hankel^* Hankel`` is diagonal (anti-diagonal
  counts) and ``Q^T Q = I``, so it is a weighted anti-diagonal average of J and
  the back-projected box variable.

Unscaled duals, over-relaxation, and residual balancing of the penalty during
the first iterations (then the penalty is frozen, which keeps the textbook
convergence guarantee). It stops when the RMS primal residual and the RMS dual
residual (both in the solver's length unit, see ``scale`` below) are below
``tol``. Everything here is in scaled units: the caller divides lengths by the
bound scale, so ``tol = 1e-3`` means a thousandth of eps.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from mrisim.estimators.hankel_ops import (
    antidiagonal_counts,
    gram_svt,
    hankel,
    hankel_adjoint,
    hankel_shape,
)

__all__ = ["AdmmState", "AdmmOptions", "admm_solve", "initial_state"]


@dataclass(frozen=True)
class AdmmOptions:
    """ADMM settings (penalties in 1/length of the scaled problem, i.e. per eps).

    Attributes
    ----------
    rho : float
        Initial penalty of the Hankel split ``J = Hankel(z)``.
    box_ratio : float
        Penalty of the box split ``u = Q z`` relative to ``rho``.
    relax : float
        Over-relaxation factor in [1, 2).
    adapt_every : int
        Residual balancing period (iterations); 0 disables it.
    adapt_until : int
        Last iteration at which the penalty may change (then it is frozen).
    max_iter : int
        Iteration limit.
    tol : float
        RMS primal and dual residual tolerance (scaled units).
    """

    rho: float = 2.0
    box_ratio: float = 16.0
    relax: float = 1.6
    adapt_every: int = 0
    adapt_until: int = 300
    max_iter: int = 5000
    tol: float = 1e-4


@dataclass(frozen=True)
class AdmmState:
    """Iterates of the ADMM, enough to warm-start a window.

    Attributes
    ----------
    z : ndarray, shape (k, L)
        Reduced trajectory (scaled).
    j : ndarray, shape (k, r, c)
        Hankel split variable.
    lam : ndarray, shape (k, r, c)
        Dual of ``J = Hankel(z)``.
    u : ndarray, shape (m, n_meas)
        Box split variable.
    mu : ndarray, shape (m, n_meas)
        Dual of ``u = Q z``.
    rho : float
        Penalty of the Hankel split when the state was saved.
    """

    z: NDArray[np.float64]
    j: NDArray[np.float64]
    lam: NDArray[np.float64]
    u: NDArray[np.float64]
    mu: NDArray[np.float64]
    rho: float

    def shifted(self, n: int) -> AdmmState:
        """The state moved ``n`` samples later (oldest dropped, newest extrapolated).

        Duals and split variables move along the Hankel anti-diagonals, so that
        entry ``(i, j)`` of the new matrices is an old entry of sample
        ``i + j + n``; samples past the old end repeat the last one.
        """
        if n == 0:
            return self
        k, n_samples = self.z.shape
        r, c = hankel_shape(n_samples)
        src = np.minimum(np.arange(n_samples) + n, n_samples - 1)
        z = self.z[:, src]
        # Entry (i, j) -> (i + n, j) while inside, else along the last row.
        ii = np.arange(r)[:, None] + n + np.zeros((1, c), dtype=int)
        jj = np.zeros((r, 1), dtype=int) + np.arange(c)[None, :]
        over = np.maximum(ii - (r - 1), 0)
        ii = ii - over
        jj = np.minimum(jj + over, c - 1)
        n_meas = self.u.shape[1]
        src_m = np.minimum(np.arange(n_meas) + n, n_meas - 1)
        return replace(
            self,
            z=z,
            j=self.j[:, ii, jj],
            lam=self.lam[:, ii, jj],
            u=self.u[:, src_m],
            mu=self.mu[:, src_m],
        )

    def rescaled(self, factor: float) -> AdmmState:
        """The state for lengths multiplied by ``factor`` (duals are unitless)."""
        if factor == 1.0:
            return self
        return replace(
            self, z=self.z * factor, j=self.j * factor, u=self.u * factor, rho=self.rho / factor
        )


def initial_state(
    z0: NDArray[np.float64], q: NDArray[np.float64], n_meas: int, rho: float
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
    return AdmmState(z=z0.copy(), j=h.copy(), lam=lam, u=u, mu=mu, rho=rho)


def admm_solve(
    q: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    state: AdmmState,
    options: AdmmOptions,
) -> tuple[AdmmState, int, bool]:
    """Run the ADMM from ``state``.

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

    Returns
    -------
    state : AdmmState
        Final iterates.
    iterations : int
        Iterations run.
    converged : bool
        Whether both residuals fell below ``options.tol``.
    """
    z, j, lam, u, mu = state.z, state.j, state.lam, state.u, state.mu
    rho = float(state.rho)
    ratio = options.box_ratio
    alpha = options.relax
    k, n_samples = z.shape
    n_meas = u.shape[1]
    counts = antidiagonal_counts(n_samples)
    n_primal = np.sqrt(j.size + u.size)
    n_dual = np.sqrt(z.size)
    qt = q.T
    converged = False
    it = 0
    for it in range(1, options.max_iter + 1):
        rho_u = ratio * rho
        # z-step: weighted anti-diagonal average of J - Lambda/rho and Q^T(u - mu/rho_u).
        num = hankel_adjoint(rho * j - lam, n_samples)
        num[:, :n_meas] += qt @ (rho_u * u - mu)
        den = rho * counts
        den[:n_meas] += rho_u
        z = num / den
        hz = hankel(z)
        qz = q @ z[:, :n_meas]
        # Over-relaxed J- and u-steps.
        hz_r = alpha * hz + (1.0 - alpha) * j
        qz_r = alpha * qz + (1.0 - alpha) * u
        j_old, u_old = j, u
        j, _ = gram_svt(hz_r + lam / rho, 1.0 / rho)
        u = np.clip(qz_r + mu / rho_u, lo, hi)
        lam = lam + rho * (hz_r - j)
        mu = mu + rho_u * (qz_r - u)
        # Residuals (RMS, scaled length units).
        r_prim = np.sqrt(np.sum((hz - j) ** 2) + np.sum((qz - u) ** 2)) / n_primal
        dz = hankel_adjoint(j - j_old, n_samples)
        dz[:, :n_meas] += ratio * (qt @ (u - u_old))
        r_dual = np.sqrt(np.sum(dz**2)) / n_dual
        if r_prim <= options.tol and r_dual <= options.tol:
            converged = True
            break
        if options.adapt_every and it % options.adapt_every == 0 and it <= options.adapt_until:
            if r_prim > 10.0 * r_dual:
                rho *= 2.0
            elif r_dual > 10.0 * r_prim:
                rho /= 2.0
    return AdmmState(z=z, j=j, lam=lam, u=u, mu=mu, rho=rho), it, converged
