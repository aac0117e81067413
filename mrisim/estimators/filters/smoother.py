"""The Rauch-Tung-Striebel smoother of the Kalman filters, on their rotation chart.

After the scan every sample is known, so each filter's posterior at a sample
can be improved with the samples after it: the RTS recursion, backwards from
the last sample,

    x_s(k) = x(k) + G(k) (x_s(k+1) - x_prior(k+1)),

with ``x_prior(k+1)`` the filter's prediction from ``x(k)`` over the time to
the next sample and the gain ``G(k) = C(k) P_prior(k+1)^-1`` (``C`` the
cross-covariance of the state and its prediction: ``P F^T`` for a linear
model). Each filter supplies its own prediction step (:class:`RtsStep`):
the constant-velocity filter its transition matrix, the UKF its sigma points
through its dynamics, exactly as filterpy's ``UnscentedKalmanFilter.rts_smoother``
does.

Why written here and not filterpy's ``rts_smoother``: the filters re-centre
their rotation chart as they go (:mod:`mrisim.estimators.filters.chart`), so
consecutive posteriors live in different charts, and the sample times (hence
``F`` and ``Q``) vary with gaps. Before each backward step ``x_s(k+1)`` is
taken from the chart of sample ``k+1`` to that of sample ``k`` (the rotation
exactly, by composing rotations; the angular rate with the inverse of the
re-centring's left Jacobian). Where the chart never moves the recursion is
filterpy's, and the tests compare the two.

The forward pass runs a copy of the estimator over every sample in order, so
the estimator itself is not touched.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from mrisim.estimators.filters.chart import TIME_EPS_S, ChartFilter
from mrisim.estimators.smoothing import interpolate_poses
from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import recentre_transform, rotation_from_local
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["FilteredStep", "RtsStep", "forward_pass", "rts_backward", "rts_smooth"]

#: ``(x, P, dt_s) -> (x_prior, gain)``: one filter's prediction and smoother gain.
RtsStep = Callable[
    [NDArray[np.float64], NDArray[np.float64], float],
    tuple[NDArray[np.float64], NDArray[np.float64]],
]


@dataclass(frozen=True)
class FilteredStep:
    """The filter's posterior after a sample: time, mean, covariance, chart."""

    t_s: float
    x: NDArray[np.float64]
    p: NDArray[np.float64]
    r_ref: NDArray[np.float64]


def forward_pass(
    estimator: ChartFilter, setup: TrackerSetup, samples: Sequence[TrackerSample]
) -> tuple[list[FilteredStep], ChartFilter]:
    """Posteriors after each sample time, from a reset copy of ``estimator`` fed every sample.

    A second sample at the same time replaces the step of the first (it is a
    second update); a sample older than the newest is ignored, as the filter
    ignores it. Returns the steps and the copy (whose :meth:`ChartFilter._rts_step`
    the backward pass uses).
    """
    f = copy.deepcopy(estimator)
    f.reset(setup)
    steps: list[FilteredStep] = []
    for sample in samples:
        f.update(sample)
        t = f.last_sample_time_s
        if t is None:
            continue
        step = FilteredStep(t, f.state, f.covariance, f.reference_rotation)
        if steps and t <= steps[-1].t_s + TIME_EPS_S:
            steps[-1] = step
        else:
            steps.append(step)
    return steps, f


def _to_chart(
    x: NDArray[np.float64],
    r_from: NDArray[np.float64],
    r_to: NDArray[np.float64],
    rotation_blocks: tuple[int, ...],
) -> NDArray[np.float64]:
    """A state in the chart of ``r_from`` expressed in the chart of ``r_to``."""
    if np.array_equal(r_from, r_to):
        return x
    w0 = Rotation.from_matrix(r_from @ r_to.T).as_rotvec()  # r_from = expm(S(w0)) r_to
    out = np.linalg.solve(recentre_transform(w0, x.size, rotation_blocks), x)
    out[:3] = Rotation.from_matrix(rotation_from_local(x[:3], r_from) @ r_to.T).as_rotvec()
    return out


def rts_backward(
    steps: Sequence[FilteredStep], step_fn: RtsStep, rotation_blocks: tuple[int, ...]
) -> list[NDArray[np.float64]]:
    """Smoothed means, each in the chart of its own step (module docstring)."""
    n = len(steps)
    out: list[NDArray[np.float64]] = [np.empty(0)] * n
    if n == 0:
        return out
    out[-1] = steps[-1].x.copy()
    for k in range(n - 2, -1, -1):
        cur, nxt = steps[k], steps[k + 1]
        x_next = _to_chart(out[k + 1], nxt.r_ref, cur.r_ref, rotation_blocks)
        x_prior, gain = step_fn(cur.x, cur.p, nxt.t_s - cur.t_s)
        out[k] = cur.x + gain @ (x_next - x_prior)
    return out


def rts_smooth(
    estimator: ChartFilter,
    setup: TrackerSetup,
    samples: Sequence[TrackerSample],
    times_s: ArrayLike,
) -> list[Pose]:
    """The filter's RTS-smoothed poses at ``times_s``.

    The smoothed poses at the sample times are interpolated to ``times_s``
    (:func:`~mrisim.estimators.smoothing.interpolate_poses`); with the default
    timing (one sample per spoke) the spoke times are sample times.
    """
    steps, filt = forward_pass(estimator, setup, samples)
    times = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if not steps:
        return [Pose.identity() for _ in times]
    means = rts_backward(steps, filt._rts_step, filt._rotation_blocks)
    knots, rots, trans = [], [], []
    for step, x in zip(steps, means, strict=True):
        if np.all(np.isfinite(x[:6])):
            knots.append(step.t_s)
            rots.append(rotation_from_local(x[:3], step.r_ref))
            trans.append(x[3:6])
    if not knots:
        return [Pose.identity() for _ in times]
    return interpolate_poses(knots, rots, trans, times)


class RtsSmoothing:
    """The ``smooth`` step of a :class:`~mrisim.estimators.filters.chart.ChartFilter`
    subclass that defines ``_rts_step``: its Rauch-Tung-Striebel smoother (:func:`rts_smooth`)."""

    def smooth(
        self, setup: TrackerSetup, samples: Sequence[TrackerSample], times_s: ArrayLike
    ) -> list[Pose]:
        """Poses at ``times_s`` from every sample: this filter's RTS smoother.

        The estimator's own state is not touched.
        """
        return rts_smooth(self, setup, samples, times_s)  # type: ignore[arg-type]
