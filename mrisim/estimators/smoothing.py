"""Non-causal pose estimates after the scan: the generic smoother and pose interpolation.

An estimator may offer ``smooth(setup, samples, times_s)`` (the contract,
:mod:`mrisim.estimators.contract`): the poses at ``times_s`` estimated from
*every* tracker sample, past and future. For one without it the generic
default is :func:`smooth_static_fits`:

1. every sample that determines the pose is reduced to its weighted
   least-squares state ``x = [vec(R); d]`` (the static fit,
   :func:`mrisim.estimators.static.least_squares_state`, rows weighted by
   ``1/sigma``, or equally when a sigma is 0);
2. at each requested time ``t`` the fits within ``half_window_s`` of ``t`` are
   fitted by a weighted polynomial in ``s - t`` of degree 2 (local quadratic
   regression, LOESS, with the tricube weight ``(1 - (|s - t| / h)^3)^3``,
   ``h`` just above the half-window so that the outermost samples count), and
   its value at ``t`` is taken; the degree drops to what the samples in the
   window support, and a window with no fit takes the nearest fit in time;
3. the state is projected to a pose (``R`` to SO(3), Kabsch).

A local quadratic follows a smooth motion without lag (its bias is of the
order of the third derivative times the window cubed) and averages the
tracker noise over the window; with noise-free samples at the requested
times and a zero half-window it returns their fits exactly.

:func:`interpolate_poses` turns poses at sample times into poses at other
times (spherical linear interpolation of the rotation, linear of the
translation, the ends held), for smoothers that estimate at the samples.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation, Slerp

from mrisim.estimators.static import least_squares_state
from mrisim.geometry.pose import Pose
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["smooth_static_fits", "interpolate_poses", "DEFAULT_HALF_WINDOW_S", "TIME_TOL_S"]

#: Default half-width of the generic smoother's window (s).
DEFAULT_HALF_WINDOW_S = 0.05

#: Times closer than this (s) count as the same instant.
TIME_TOL_S = 1e-9


def _fits(
    setup: TrackerSetup, samples: Sequence[TrackerSample]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Times (n,) and static-fit states (n, 12) of the samples that determine the pose."""
    b = setup.observation_matrix
    sigma = setup.noise_sigma
    weights = 1.0 / sigma if np.all(sigma > 0) else None  # noise-free rows: equal weights
    times, states = [], []
    for sample in samples:
        x = least_squares_state(sample.y, b, weights=weights)
        if x is not None and np.all(np.isfinite(x)):
            times.append(float(sample.t_s))
            states.append(x)
    return np.array(times), np.array(states).reshape(-1, 12)


def _local_fit(
    dt: NDArray[np.float64], states: NDArray[np.float64], h: float, degree: int
) -> NDArray[np.float64]:
    """Value at 0 of the tricube-weighted polynomial fit of ``states`` (m, 12) at offsets ``dt``."""
    if h > 0:
        w = (1.0 - (np.abs(dt) / h) ** 3) ** 3
    else:
        w = np.ones_like(dt)
    distinct = np.unique(np.round(dt / TIME_TOL_S)).size
    deg = min(degree, distinct - 1)
    if deg <= 0:
        return (w[:, None] * states).sum(axis=0) / w.sum()
    scale = max(float(np.abs(dt).max()), TIME_TOL_S)
    design = np.vander(dt / scale, deg + 1, increasing=True)
    sw = np.sqrt(w)[:, None]
    coef, *_ = np.linalg.lstsq(design * sw, states * sw, rcond=None)
    return coef[0]


def smooth_static_fits(
    setup: TrackerSetup,
    samples: Sequence[TrackerSample],
    times_s: ArrayLike,
    *,
    half_window_s: float = DEFAULT_HALF_WINDOW_S,
    degree: int = 2,
) -> list[Pose]:
    """The generic smoother of the module docstring.

    Parameters
    ----------
    setup : TrackerSetup
        Reference geometry and noise (``B``, the row sigmas).
    samples : sequence of TrackerSample
        Every tracker sample, in time order.
    times_s : array_like, shape (n,)
        Where to estimate the pose (s).
    half_window_s : float
        Half-width of the local fit (s), >= 0.
    degree : int
        Polynomial degree of the local fit (2: quadratic).

    Returns
    -------
    list of Pose
        One per time; the reference pose where no sample determines one.
    """
    if not half_window_s >= 0:
        raise ValueError(f"half_window_s must be >= 0, got {half_window_s!r}")
    times = np.asarray(times_s, dtype=np.float64).reshape(-1)
    t_fit, states = _fits(setup, samples)
    if t_fit.size == 0:
        return [Pose.identity() for _ in times]
    h = half_window_s * (1.0 + 1e-6) + TIME_TOL_S
    reach = 2.0 * (half_window_s + TIME_TOL_S)  # candidates, then the exact test below
    lo = np.searchsorted(t_fit, times - reach, side="left")
    hi = np.searchsorted(t_fit, times + reach, side="right")
    poses = []
    for t, a, b in zip(times, lo, hi, strict=True):
        dt = t_fit[a:b] - t
        near = np.abs(dt) <= half_window_s + TIME_TOL_S
        if not near.any():
            x = states[int(np.argmin(np.abs(t_fit - t)))]
        else:
            x = _local_fit(dt[near], states[a:b][near], h, degree)
        poses.append(Pose.from_state_vector(x))
    return poses


def interpolate_poses(
    knot_times_s: ArrayLike,
    rotations: ArrayLike,
    translations_mm: ArrayLike,
    times_s: ArrayLike,
) -> list[Pose]:
    """Poses at ``times_s`` from poses at increasing ``knot_times_s`` (ends held).

    Rotations by spherical linear interpolation (:class:`scipy.spatial.transform.Slerp`),
    translations linearly; a time within :data:`TIME_TOL_S` of a knot gets
    that knot's pose exactly.
    """
    knots = np.asarray(knot_times_s, dtype=np.float64).reshape(-1)
    rot = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    trans = np.asarray(translations_mm, dtype=np.float64).reshape(-1, 3)
    times = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if knots.size == 0:
        return [Pose.identity() for _ in times]
    if knots.size == 1:
        return [Pose(rot[0], trans[0]) for _ in times]
    slerp = Slerp(knots, Rotation.from_matrix(rot))
    clamped = np.clip(times, knots[0], knots[-1])
    r_at = slerp(clamped).as_matrix()
    d_at = np.stack([np.interp(clamped, knots, trans[:, i]) for i in range(3)], axis=1)
    idx = np.clip(np.searchsorted(knots, clamped), 0, knots.size - 1)
    prev = np.clip(idx - 1, 0, knots.size - 1)
    out = []
    for k, t in enumerate(clamped):
        hit = idx[k] if abs(knots[idx[k]] - t) <= TIME_TOL_S else prev[k]
        if abs(knots[hit] - t) <= TIME_TOL_S:
            out.append(Pose(rot[hit], trans[hit]))
        else:
            out.append(Pose(r_at[k], d_at[k]))
    return out
