"""A constant-velocity Kalman filter that estimates its process noise from its innovations.

The filter is ``kalman_cv`` (:mod:`~mrisim.estimators.filters.kalman_cv`: the
static fit of each sample, ``z = [w; d]`` in the rotation chart, a linear
filter of ``x = [w; d; dw/dt; dd/dt]`` under white acceleration), except that
the two spectral densities of the acceleration, ``q_rot`` (rad^2/s^3) and
``q_trans`` (mm^2/s^3), are not fixed: they are estimated online by
innovation-based covariance matching (Mehra 1972; Mohamed and Schwarz 1999,
"Adaptive Kalman filtering for INS/GPS", J. Geodesy 73:193-203).

One step of a fast tracker tells little about the process noise: over
``dt = 5 ms`` a white acceleration of density ``q`` adds ``q dt^3 / 3`` to a
pose's variance, far below the fit's noise. The matching is therefore done on
the innovation of a *longer* prediction: with the posterior ``(x_j, P_j)`` of
the newest update at least ``match_horizon_s`` before the current one
(``T = t_k - t_j``), the prediction error ``v = z_k - H F(T) x_j`` has, under
the model, on each group ``g`` (the three rotation and the three translation
components)

    E[v_g^T v_g] = tr_g(H F(T) P_j F(T)^T H^T + R_k) + q_g tr_g(H Q1(T) H^T)

(``Q1(T)`` the process noise of a unit density over ``T``, which grows as
``T^3``). The instantaneous matching estimate

    q_g* = (v_g^T v_g - tr_g(H F P_j F^T H^T + R_k)) / tr_g(H Q1(T) H^T)

is unbiased but noisy (and often negative), so the density is its
exponentially weighted mean with forgetting time ``adapt_time_s``:
``q_g <- (1 - a) q_g + a q_g*``, ``a = 1 - exp(-dt / adapt_time_s)``, held
within ``[min, max]``. Averaging the recent innovations is the
covariance-matching step of the references, done on the trace of each group
(one density per group, as the filter has) instead of the full matrix. The
next prediction uses the new density: a movement raises the prediction errors
and with them ``q``, which shortens the filter's memory; a still head lowers
it, and the filter averages over longer. No ``nu`` or density needs guessing:
the ``accel_psd_*`` parameters are only the starting values.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from mrisim.estimators.filters.chart import TIME_EPS_S, positive_definite
from mrisim.estimators.filters.kalman_cv import (
    KalmanCvEstimator,
    cv_process_noise,
    cv_transition,
)
from mrisim.estimators.filters.params import AdaptiveCvParams, KalmanCvParams
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["AdaptiveCvEstimator", "matching_estimate"]

_GROUPS = (slice(0, 3), slice(3, 6))


def matching_estimate(
    innovation: NDArray[np.float64],
    s_without_q: NDArray[np.float64],
    hq1h: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Instantaneous covariance-matching densities ``q*`` (2,) for rotation and translation.

    Parameters
    ----------
    innovation : ndarray, shape (6,)
        ``v = z - H x-``.
    s_without_q : ndarray, shape (6, 6)
        ``H F P F^T H^T + R``: the innovation covariance without process noise.
    hq1h : ndarray, shape (6, 6)
        ``H Q1 H^T`` for a unit density in both groups.
    """
    out = np.empty(2)
    for k, g in enumerate(_GROUPS):
        num = float(innovation[g] @ innovation[g]) - float(np.trace(s_without_q[g, g]))
        out[k] = num / float(np.trace(hq1h[g, g]))
    return out


class AdaptiveCvEstimator(KalmanCvEstimator):
    """Constant-velocity filter whose acceleration densities follow the innovations.

    Parameters
    ----------
    params : AdaptiveCvParams, optional
        The parameters below as one object; keywords override its fields.
    adapt_time_s : float
        Forgetting time of the matching average (s).
    match_horizon_s : float
        Span of the prediction whose error is matched (s).
    min_accel_psd_*, max_accel_psd_* : float
        Bounds of the estimated densities (rad^2/s^3, mm^2/s^3).
    accel_psd_rotation_rad2_s3, accel_psd_translation_mm2_s3 : float
        The densities at the first sample.
    initial_*_var_*, recentre_deg, fit, outlier_sigma
        As for ``kalman_cv``.

    Notes
    -----
    Its ``smooth`` is ``kalman_cv``'s Rauch-Tung-Striebel smoother with the
    densities of the last forward step (the forward pass adapts them first),
    not with each step's own.
    """

    name = "adaptive"
    Params = AdaptiveCvParams

    def __init__(self, params: AdaptiveCvParams | None = None, /, **overrides: object) -> None:
        p = AdaptiveCvParams.build(params, **overrides)
        super().__init__(_cv_params(p))
        self.params = p
        self._lo = np.array([p.min_accel_psd_rotation_rad2_s3, p.min_accel_psd_translation_mm2_s3])
        self._hi = np.array([p.max_accel_psd_rotation_rad2_s3, p.max_accel_psd_translation_mm2_s3])
        self._q0 = np.clip(
            np.array([p.accel_psd_rotation_rad2_s3, p.accel_psd_translation_mm2_s3]),
            self._lo,
            self._hi,
        )
        self._set_q(self._q0)
        self._horizon_s = p.match_horizon_s
        self._history: deque = deque()

    @property
    def densities(self) -> NDArray[np.float64]:
        """The current estimates ``[q_rot (rad^2/s^3), q_trans (mm^2/s^3)]``."""
        return self._q.copy()

    def _set_q(self, q: NDArray[np.float64]) -> None:
        """The densities, and the per-parameter ones the extrapolation in ``predict`` uses."""
        self._q = np.array(q, dtype=np.float64)
        self._psd = np.repeat(self._q, 3)

    def reset(self, setup: TrackerSetup) -> None:
        """As ``kalman_cv``; the densities start again from ``accel_psd_*``."""
        super().reset(setup)
        self._set_q(self._q0)
        self._history: deque = deque()

    def update(self, sample: TrackerSample) -> None:
        """Predict over the time since the last fit with the current densities, match, update."""
        kf = self._require_filter()
        t_s = float(sample.t_s)
        if self._t_last_s is not None and t_s - self._t_last_s < -TIME_EPS_S:
            return
        measurement = self._measure(np.asarray(sample.y, dtype=np.float64))
        if self._t_last_s is None:
            self._t_last_s = t_s
        if measurement is None:
            return  # time advances: the next step spans the gap
        dt_s = t_s - self._t_last_s
        self._t_last_s = t_s
        z, r = measurement
        if dt_s > TIME_EPS_S:
            self._match(t_s, z, r, dt_s)
            kf.predict(F=cv_transition(dt_s), Q=cv_process_noise(dt_s, self._psd))
        kf.update(z, R=r)
        kf.P = positive_definite(kf.P)
        self._maybe_recentre()
        self._history.append((t_s, kf.x.copy(), kf.P.copy(), self._r_ref.copy()))
        while len(self._history) > 1 and t_s - self._history[1][0] >= self._horizon_s - TIME_EPS_S:
            self._history.popleft()

    def _match(self, t_s: float, z, r, dt_s: float) -> None:  # noqa: ANN001
        """Update the densities from the prediction error over ``match_horizon_s``."""
        if not self._history:
            return  # no fit yet (the first samples determined no pose)
        t_j, x_j, p_j, r_ref_j = self._history[0]
        span = t_s - t_j
        if span < self._horizon_s - TIME_EPS_S or not np.allclose(r_ref_j, self._r_ref):
            return  # too little history yet, or the chart moved since
        f = cv_transition(span)
        h = self._require_filter().H
        v = z - h @ (f @ x_j)
        s0 = h @ f @ p_j @ f.T @ h.T + r
        hq1h = h @ cv_process_noise(span, np.ones(6)) @ h.T
        q_star = matching_estimate(v, s0, hq1h)
        a = 1.0 - np.exp(-dt_s / self.params.adapt_time_s)
        self._set_q(np.clip((1.0 - a) * self._q + a * q_star, self._lo, self._hi))


def _cv_params(p: AdaptiveCvParams) -> KalmanCvParams:
    """The ``kalman_cv`` parameters of an adaptive filter's (its starting densities)."""
    fields = set(KalmanCvParams.model_fields)
    return KalmanCvParams(**{k: v for k, v in p.model_dump().items() if k in fields})
