"""How often one tracker sample's box is empty: the measurement behind the Hankel bound rule.

    python benchmarks/hankel_feasibility.py       # fractions at 1, 2, 3 sigma

:func:`infeasible_fractions` measures how often one sample's box
``|y_t - B x| <= eps`` is empty (an exact Chebyshev LP per sample) and how
often the bound rule of :func:`~mrisim.estimators.hankel.window.feasible_bounds`
enlarges it. The accuracy of the estimators on tracker samples alone (no MRI)
is measured by the tracking studies (:mod:`mrisim.experiments.study`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog

from mrisim.estimators.hankel.window import feasible_bounds
from mrisim.tracker.model import TrackerConfig, simulate_tracking

__all__ = ["chebyshev_residual", "infeasible_fractions"]


def chebyshev_residual(y: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """``min_x |y - B x|_inf`` over the finite entries of one sample (LP, HiGHS)."""
    ok = np.isfinite(y)
    bo, yo = b[ok], y[ok]
    n = b.shape[1]
    ones = np.ones((bo.shape[0], 1))
    res = linprog(
        np.r_[np.zeros(n), 1.0],
        A_ub=np.block([[bo, -ones], [-bo, -ones]]),
        b_ub=np.r_[yo, -yo],
        bounds=(None, None),
        method="highs",
    )
    return float(res.fun)


class _Still:
    def rotations_translations(self, t_s):
        n = np.asarray(t_s).size
        return np.repeat(np.eye(3)[None], n, 0), np.zeros((n, 3))


def infeasible_fractions(
    eps_sigmas: tuple[float, ...] = (1.0, 2.0, 3.0),
    *,
    n_samples: int = 2000,
    config: TrackerConfig | None = None,
    rng: np.random.Generator | None = None,
) -> dict[float, dict[str, float]]:
    """Fraction of samples whose box is empty, and whose bound the rule enlarges.

    Parameters
    ----------
    eps_sigmas : tuple of float
        Bounds in units of sigma.
    n_samples : int
        Tracker samples (the first, the reference, is left out).
    config : TrackerConfig, optional
        Tracker (default: 4 points, 2 vectors, sigma 0.1, reference = first
        measurement). Pose does not matter for feasibility; a still head is used.
    rng : numpy.random.Generator, optional
        Noise source (default seed 0).

    Returns
    -------
    dict
        ``{k: {"infeasible": f, "enlarged": g}}`` for each ``k`` in ``eps_sigmas``.
    """
    cfg = TrackerConfig() if config is None else config
    rng = np.random.default_rng(0) if rng is None else rng
    period = cfg.period_s
    setup, samples = simulate_tracking(_Still(), cfg, (n_samples) * period, rng)
    b = setup.observation_matrix
    sigma = setup.noise_sigma
    y = np.array([s.y for s in samples[1:]])
    cheb = np.array([chebyshev_residual(row / sigma, b / sigma[:, None]) for row in y])
    out = {}
    for k in eps_sigmas:
        enlarged = feasible_bounds(y, b, k * sigma) > k * sigma * (1 + 1e-12)
        out[float(k)] = {
            "infeasible": float(np.mean(cheb > k)),
            "enlarged": float(np.mean(enlarged.any(axis=1))),
        }
    return out


if __name__ == "__main__":
    for k, v in infeasible_fractions().items():
        print(f"eps = {k:g} sigma: infeasible {v['infeasible']:.1%}, enlarged {v['enlarged']:.1%}")
