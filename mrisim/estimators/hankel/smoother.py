"""The Hankel estimator after the scan: the window problem on a centred window.

The prospective estimator solves each window with the newest sample at its end
and inpaints the future. After the scan every sample is known, so the pose at
sample ``j`` is taken from the same problem on the window *centred* on ``j``
(``w/2`` samples before and after it) with no free samples (horizon 0): the
paper's denoising of the observations by the nuclear norm of their Hankel
matrix, without prediction. Near either end of the record the window keeps
its length and stops at the end, so sample ``j`` sits off-centre in it; a
record shorter than one window is one window.

The samples are placed on the tracker's period grid as the estimator does
(a gap of whole periods becomes missing samples). Consecutive windows are
warm-started from the previous one, shifted. The poses at the sample times
are interpolated to the requested times
(:func:`~mrisim.estimators.smoothing.interpolate_poses`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.estimators.hankel.params import HankelParams
from mrisim.estimators.hankel.window import WarmStart, solve_window
from mrisim.estimators.smoothing import interpolate_poses, smooth_static_fits
from mrisim.geometry.pose import Pose
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["gridded_samples", "smooth_centred"]


def gridded_samples(
    samples: Sequence[TrackerSample], period_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Samples on the period grid from the first one: times (n,) and ``y`` (n, m), NaN in gaps.

    A sample that falls on an occupied slot (not newer than the previous
    one by at least half a period) is left out, as the estimator leaves it out.
    """
    t0 = float(samples[0].t_s)
    slots = [int(round((float(s.t_s) - t0) / period_s)) for s in samples]
    n = max(slots) + 1
    y = np.full((n, np.asarray(samples[0].y).size), np.nan)
    last = -1
    for slot, sample in zip(slots, samples, strict=True):
        if slot > last:
            y[slot] = sample.y
            last = slot
    return t0 + period_s * np.arange(n), y


def smooth_centred(
    setup: TrackerSetup,
    samples: Sequence[TrackerSample],
    times_s: ArrayLike,
    *,
    params: HankelParams,
) -> list[Pose]:
    """Poses at ``times_s`` from the centred-window problems (module docstring).

    Parameters
    ----------
    setup : TrackerSetup
        ``B``, the noise and the period.
    samples : sequence of TrackerSample
        Every sample, in time order.
    times_s : array_like
        Where to estimate (s).
    params : HankelParams
        The estimator's window, bounds and solver settings.
    """
    times = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if not samples:
        return [Pose.identity() for _ in times]
    b = setup.observation_matrix
    eps = (
        np.full(b.shape[0], params.eps_mm)
        if params.eps_mm is not None
        else params.eps_sigma * setup.noise_sigma
    )[None, :]
    t_grid, y = gridded_samples(samples, setup.period_s)
    n = t_grid.size
    length = min(params.window + 1, n)
    half = params.window // 2
    states = np.full((12, n), np.nan)
    warm: WarmStart | None = None
    prev_start: int | None = None
    x: NDArray[np.float64] | None = None
    for j in range(n):
        start = min(max(j - half, 0), n - length)
        if start != prev_start:
            if n == 1 or not np.isfinite(y[start : start + length]).any():
                x = None
            else:
                if warm is not None and prev_start is not None and params.warm_start:
                    warm = warm.shifted(start - prev_start)
                result = solve_window(
                    y[start : start + length],
                    b,
                    eps,
                    0,
                    warm=warm if params.warm_start else None,
                    solver=params.solver,
                    options=params.solver_options,
                )
                x, warm = result.x, result.warm
            prev_start = start
        if x is not None:
            states[:, j] = x[:, j - start]
    ok = np.all(np.isfinite(states), axis=0)
    if not ok.any():  # a record too short for any window: the samples' own fits
        return smooth_static_fits(setup, samples, times, half_window_s=0.0)
    poses = [Pose.from_state_vector(states[:, j]) for j in np.flatnonzero(ok)]
    return interpolate_poses(
        t_grid[ok],
        np.array([p.rotation for p in poses]),
        np.array([p.translation_mm for p in poses]),
        times,
    )
