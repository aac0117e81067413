"""Unscented Kalman filter on a local rotation vector and the translation.

This is the paper's comparison method: state ``x = [w (3) rad; d (3) mm]`` with
``R = expm(S(w)) R_ref`` (``S(w)`` the skew matrix of ``w``, so ``expm(S(w))``
is the rotation with rotation vector ``w``), random-walk dynamics
``x(k+1) = x(k) + gamma(k)``, ``gamma ~ N(0, nu I)`` per sample period, and the
observation ``y = B [vec(R); d]`` with Gaussian noise of the tracker's sigma.
filterpy's :class:`~filterpy.kalman.UnscentedKalmanFilter` with
:class:`~filterpy.kalman.MerweScaledSigmaPoints` does the work.

Re-centring (:mod:`mrisim.estimators.filters.chart`). The paper filters
``S`` itself (``R_ref = I`` for ever). Here,
whenever the rotation part of the posterior mean exceeds ``recentre_deg``, it is
folded into the reference, ``R_ref <- expm(S(w)) R_ref``, and ``w`` is reset to
zero. The covariance is transported to the new chart with the SO(3) left
Jacobian ``J_l(w)`` (``expm(S(w + delta)) = expm(S(J_l(w) delta)) expm(S(w))``
to first order), so nothing is lost. For motions below the threshold the filter
is exactly the paper's; above it, ``w`` stays small, the sigma points stay far
from the rotation vector's singularity at pi and the estimate is a rotation for
any motion (20-degree turns included).

Timing. The filter holds the posterior at the newest sample time ``t_n``.
``update`` first runs the filter's own predict step over
``sample.t_s - t_n`` (one sample period normally; an all-missing sample still
advances time), then updates on the finite rows. ``predict(t_s)`` runs the same
predict step over ``t_s - t_n`` (``h = (t_s - t_n) / period`` sample periods,
1 with the default timing) on saved copies of the mean and covariance, which are
restored afterwards, so asking for a pose never changes what the next update
sees. Subclasses may swap the dynamics by overriding :meth:`UkfEstimator._fx`
and :meth:`UkfEstimator._process_noise`.

After the scan, :meth:`UkfEstimator.smooth` runs the unscented
Rauch-Tung-Striebel smoother over every sample
(:mod:`mrisim.estimators.filters.smoother`), through the same dynamics.
"""

from __future__ import annotations

from functools import partial

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from numpy.typing import NDArray

from mrisim.estimators.filters.chart import TIME_EPS_S, ChartFilter, positive_definite
from mrisim.estimators.filters.params import UkfParams
from mrisim.estimators.filters.smoother import RtsSmoothing
from mrisim.estimators.outliers import gate_outliers
from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import rotation_from_local
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["UkfEstimator"]


def _observe(
    x: NDArray[np.float64],
    *,
    b_rot: NDArray[np.float64],
    b_trans: NDArray[np.float64],
    r_ref: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Measurement function ``h(x) = B_rot vec(expm(S(w)) R_ref) + B_trans d`` on kept rows."""
    rot = rotation_from_local(x[:3], r_ref)
    return b_rot @ rot.reshape(9, order="F") + b_trans @ x[3:]


class UkfEstimator(RtsSmoothing, ChartFilter):
    """The paper's UKF: random walk on ``(w, d)``, exact nonlinear observation model.

    Parameters
    ----------
    params : UkfParams, optional
        The parameters below as one object; keywords override its fields.
    nu : float
        Random-walk variance per sample period, in rad^2 for the rotation
        vector and mm^2 for the translation (the paper's single ``nu``, swept
        over 1e-10 .. 1). The default 1e-4 gives the translation a steady-state
        gain of about 0.08 for the default tracker (4 points, 2 vectors,
        0.1 mm; static-fit variance 0.0137 mm^2 per axis): a memory of about
        12 samples (60 ms) and, on a still head, about a sixth of the static
        fit's translation jitter. The rotation (static-fit variance about
        1.4e-6 rad^2) is filtered far less (gain about 0.99 on its own; its
        jitter is 0.6 to 1 times the static fit's): one ``nu`` cannot suit
        both units, which is the paper's model; ``nu_rotation_rad2 = 1e-8``
        smooths the rotation about as much as the translation.
    nu_rotation_rad2, nu_translation_mm2 : float, optional
        Separate random-walk variances per sample period that override ``nu``
        for the rotation vector (rad^2) or the translation (mm^2).
    alpha, beta, kappa : float
        Merwe scaled sigma-point parameters (spread, prior-distribution
        weight, secondary scaling); 0.1, 2 and 0 by default.
    initial_rotation_var_rad2 : float
        Prior variance of each rotation-vector component at the first sample
        (rad^2); default (2 deg)^2.
    initial_translation_var_mm2 : float
        Prior variance of each translation component at the first sample
        (mm^2); default (2 mm)^2.
    recentre_deg : float or None
        Fold the rotation estimate into the reference when its angle exceeds
        this (deg, in [0, 90]); 0 re-centres after every update, None never
        (the paper's parametrisation). Default 10.
    outlier_sigma : float or None
        Before each update, treat as missing the points and vectors that lie
        more than this many sigmas from the sample's rigid fit
        (:mod:`~mrisim.estimators.outliers`); None (default) takes every
        sample as it comes, as the paper's filter does.

    Notes
    -----
    The prior at the first sample is the reference pose (identity), which is
    the true pose at t = 0 by the simulator's convention (exactly so when the
    reference is the first measurement); every sample, the first included,
    is then an ordinary update. With the default prior the first update lands
    on the first sample's weighted least-squares fit to within a fraction of
    its noise.
    """

    name = "ukf"
    Params = UkfParams

    def __init__(self, params: UkfParams | None = None, /, **overrides: object) -> None:
        self.params = UkfParams.build(params, **overrides)
        p = self.params
        self._nu = np.array(p.nu_per_axis)
        self._p_init = np.diag(
            [p.initial_rotation_var_rad2] * 3 + [p.initial_translation_var_mm2] * 3
        )
        self._recentre_rad = p.recentre_rad
        self._setup: TrackerSetup | None = None
        self._reset_chart()

    # -- dynamics (override to swap the model) ---------------------------------

    def _fx(self, x: NDArray[np.float64], dt_s: float) -> NDArray[np.float64]:
        """Random-walk transition: the mean stays."""
        return x

    def _process_noise(self, dt_s: float) -> NDArray[np.float64]:
        """``nu I`` per sample period, scaled by ``dt_s / period`` (a Wiener process)."""
        assert self._setup is not None
        return np.diag(self._nu * (dt_s / self._setup.period_s))

    # -- contract ----------------------------------------------------------------

    def reset(self, setup: TrackerSetup) -> None:
        """Store the observation model; the prior is set at the first sample."""
        self._setup = setup
        self._b = setup.observation_matrix
        self._sigma = setup.noise_sigma
        self._reset_chart()
        p = self.params
        points = MerweScaledSigmaPoints(6, alpha=p.alpha, beta=p.beta, kappa=p.kappa)
        self._kf = UnscentedKalmanFilter(
            dim_x=6, dim_z=self._b.shape[0], dt=setup.period_s, hx=None, fx=self._fx, points=points
        )
        self._kf.x = np.zeros(6)
        self._kf.P = self._p_init.copy()

    def update(self, sample: TrackerSample) -> None:
        """Predict to the sample's time, then update on its finite rows.

        A sample older than the newest one processed is ignored (the filter
        does not smooth backwards); one at the same time is a second update.
        """
        kf = self._require_filter()
        if self._t_last_s is None:
            self._t_last_s = float(sample.t_s)
            kf.compute_process_sigmas(0.0)
        else:
            dt_s = float(sample.t_s) - self._t_last_s
            if dt_s < -TIME_EPS_S:
                return
            if dt_s <= TIME_EPS_S:
                kf.compute_process_sigmas(0.0)
            else:
                self._advance(dt_s)
                self._t_last_s = float(sample.t_s)
        y = np.asarray(sample.y, dtype=np.float64)
        if self.params.outlier_sigma is not None and self._setup is not None:
            y = gate_outliers(y, self._setup, self.params.outlier_sigma).y
        ok = np.isfinite(y)
        if not ok.any():
            return
        saved = (kf.x.copy(), kf.P.copy())
        hx = partial(_observe, b_rot=self._b[ok, :9], b_trans=self._b[ok, 9:], r_ref=self._r_ref)
        try:
            kf.update(y[ok], R=np.diag(self._sigma[ok] ** 2), hx=hx)
        except np.linalg.LinAlgError:
            kf.x, kf.P = saved
            return
        if not (np.all(np.isfinite(kf.x)) and np.all(np.isfinite(kf.P))):
            kf.x, kf.P = saved
            return
        kf.P = positive_definite(kf.P)
        self._maybe_recentre()

    def predict(self, t_s: float) -> Pose:
        """Pose expected at ``t_s``: the filter's predict step over ``t_s - t_n``, on a copy.

        Before the first sample this is the prior mean (the reference pose);
        for ``t_s`` at or before the newest sample it is the current posterior.
        """
        kf = self._require_filter()
        if self._t_last_s is None:
            return Pose.identity()
        x = kf.x.copy()
        dt_s = float(t_s) - self._t_last_s
        if dt_s > TIME_EPS_S:
            saved = (kf.x.copy(), kf.P.copy(), kf.x_prior.copy(), kf.P_prior.copy())
            try:
                self._advance(dt_s)
                x = kf.x.copy()
            except np.linalg.LinAlgError:
                pass
            finally:
                kf.x, kf.P, kf.x_prior, kf.P_prior = saved
        return self._pose_of(x)

    def _rts_step(
        self, x: NDArray[np.float64], p: NDArray[np.float64], dt_s: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Sigma points of ``(x, P)`` through the dynamics: the prediction and the gain.

        As filterpy's ``UnscentedKalmanFilter.rts_smoother``, with the process
        noise of the step's own ``dt_s``.
        """
        if dt_s <= TIME_EPS_S:
            return x, np.eye(x.size)
        points = self._require_filter().points_fn
        sigmas = points.sigma_points(x, p)
        moved = np.array([self._fx(s, dt_s) for s in sigmas])
        x_prior = points.Wm @ moved
        dev_f = moved - x_prior
        dev_x = sigmas - x
        p_prior = (dev_f.T * points.Wc) @ dev_f + self._process_noise(dt_s)
        cross = (dev_x.T * points.Wc) @ dev_f
        gain = np.linalg.solve(p_prior.T, cross.T).T
        return x_prior, gain

    # -- internals -------------------------------------------------------------------

    def _advance(self, dt_s: float) -> None:
        """The filter's own predict step over ``dt_s`` (mutates the filter)."""
        kf = self._require_filter()
        kf.Q = self._process_noise(dt_s)
        kf.predict(dt=dt_s)
        kf.P = 0.5 * (kf.P + kf.P.T)
