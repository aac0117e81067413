"""Compiling the Hankel solvers' numba kernels once, outside any timed step.

The kernels are compiled by numba on their first call and cached on disk
(``cache=True``: numba's cache directory, by default ``__pycache__`` beside the
modules, or ``NUMBA_CACHE_DIR``). A fresh installation therefore pays the
compilation once, and every later process only loads the cache.
:func:`compile_kernels` makes that first call on a small generated window,
for every kernel the solvers use, with the argument types they always use
(:mod:`~mrisim.estimators.hankel.kernel_args`); :func:`ensure_compiled` does
it once per process. :class:`~mrisim.estimators.hankel.HankelEstimator` calls
:func:`ensure_compiled` in ``reset``, before the first sample, so that neither
the compilation nor the loading of the cache falls in a timed step; the
``mrisim warmup`` command calls :func:`compile_kernels` after an installation,
so that the first run does not compile either. ``docs/hankel.md`` records
what it costs.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial.transform import Rotation

from mrisim.estimators.hankel.window import solve_window
from mrisim.tracker.samples import default_points_mm, default_vectors, observation_matrix

__all__ = ["compile_kernels", "ensure_compiled"]

_COMPILED = False


def _window(n_samples: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A small nod seen by the default tracker: samples (n, 18) and B (18, 12)."""
    b = observation_matrix(default_points_mm(), default_vectors())
    angles = np.deg2rad(2.0) * np.sin(np.linspace(0.0, 2.0, n_samples))
    rot = Rotation.from_rotvec(np.outer(angles, [1.0, 0.0, 0.0])).as_matrix()
    x = np.concatenate(
        [rot.transpose(0, 2, 1).reshape(n_samples, 9), np.outer(angles, [0.0, 20.0, 10.0])],
        axis=1,
    )
    return x @ b.T + 0.1 * rng.standard_normal((n_samples, b.shape[0])), b


def compile_kernels() -> float:
    """Call every kernel once: compiles it, or loads it from numba's cache.

    Runs a cold and a warm window of the active-set solver (the ADMM's cold
    start, the feasible start, the active-set kernel, the bound rule), an ADMM
    window and the objective.

    Returns
    -------
    float
        Wall time (s).
    """
    global _COMPILED
    start = time.perf_counter()
    rng = np.random.default_rng(0)
    y, b = _window(12, rng)
    eps = np.full(b.shape[0], 0.1)
    cold = solve_window(y[:-1], b, eps, 1)
    warm = solve_window(y[1:], b, eps, 1, warm=cold.warm.shifted(1))
    _ = warm.objective
    solve_window(y[1:], b, eps, 1, solver="admm", warm=cold.warm.shifted(1))
    _COMPILED = True
    return time.perf_counter() - start


def ensure_compiled() -> None:
    """:func:`compile_kernels`, once per process."""
    if not _COMPILED:
        compile_kernels()
