"""Constant-velocity linear Kalman filter on the static fit's six pose parameters.

What a practitioner would try after the paper's random-walk UKF: each sample is
first reduced to a pose by the static least-squares fit
(:func:`mrisim.estimators.static.least_squares_state`, then the nearest
rotation), expressed as ``z = [w (3) rad; d (3) mm]`` with
``R_fit = expm(S(w)) R_ref``; a linear Kalman filter (filterpy's
:class:`~filterpy.kalman.KalmanFilter`) then tracks
``x = [w; d; dw/dt (rad/s); dd/dt (mm/s)]`` under constant-velocity dynamics
driven by white acceleration noise (the continuous Wiener-process-acceleration
model, spectral densities settable separately for rotation and translation).

Measurement noise. The covariance of one static fit is propagated from the
tracker noise: ``Cov(x12) = (B_k^T W B_k)^-1`` over the measured rows ``k``
(``W = diag(1/sigma^2)``), mapped to ``z`` to first order through the
projection to SO(3) (``vec(E) -> vex(skew(E R^T))``) and the chart
(``J_l(w)^-1``). Noise in the reference ``P0, V0`` (the first measurement, by
default) is not part of it. A sample with missing entries, where the
12-parameter fit is nearly determined and its noise blows up, is reduced to
its rigid fit instead (:mod:`~mrisim.estimators.rigid_fit`), whose covariance
is the inverse of its Gauss-Newton information ``(J^T W J)^-1``; ``fit:
rigid`` uses the rigid fit for every sample. A sample that does not
determine the pose advances time without an update.

Re-centring (:mod:`mrisim.estimators.filters.chart`) and timing are as in
:mod:`mrisim.estimators.filters.ukf`: the rotation
estimate is folded into ``R_ref`` beyond ``recentre_deg`` (mean and covariance
of the angle and its rate transported with ``J_l``), and ``predict(t_s)``
propagates the posterior at the newest sample time by ``t_s - t_n`` with
filterpy's functional ``predict`` on copies, leaving the filter untouched.

After the scan, :meth:`KalmanCvEstimator.smooth` runs the Rauch-Tung-Striebel
smoother of this model over every sample
(:mod:`mrisim.estimators.filters.smoother`).
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter
from filterpy.kalman import predict as kf_predict
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from mrisim.estimators.filters.chart import TIME_EPS_S, ChartFilter, positive_definite
from mrisim.estimators.filters.params import KalmanCvParams
from mrisim.estimators.filters.smoother import RtsSmoothing
from mrisim.estimators.outliers import gate_outliers
from mrisim.estimators.rigid_fit import rigid_fit
from mrisim.estimators.static import least_squares_state
from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import project_to_so3, so3_left_jacobian_inverse
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["KalmanCvEstimator", "static_fit_pose_covariance", "cv_transition", "cv_process_noise"]

# Basis of 3x3 matrices E_m with vec(E_m) = e_m (column-major): E[m, i, j] = 1 for m = i + 3 j.
_VEC_BASIS = np.zeros((9, 3, 3))
for _m in range(9):
    _VEC_BASIS[_m, _m % 3, _m // 3] = 1.0


def _projection_jacobian(rotation: ArrayLike) -> NDArray[np.float64]:
    """3x9 map from a perturbation ``vec(E)`` of ``R`` to its SO(3) projection's left increment.

    For ``R + E`` the nearest rotation is ``expm(S(omega)) R`` to first order with
    ``S(omega) = (A - A^T) / 2``, ``A = E R^T`` (the polar factor of ``I + A``).
    """
    a = _VEC_BASIS @ np.asarray(rotation, dtype=np.float64).T
    k = 0.5 * (a - a.transpose(0, 2, 1))
    return np.stack([k[:, 2, 1], k[:, 0, 2], k[:, 1, 0]])


def static_fit_pose_covariance(
    rotation: ArrayLike,
    observation_matrix: ArrayLike,
    sigma: ArrayLike,
    measured: ArrayLike,
) -> NDArray[np.float64]:
    """First-order covariance (6, 6) of the static fit's ``[omega (rad); d (mm)]``.

    Parameters
    ----------
    rotation : array_like, shape (3, 3)
        The fitted rotation (where the projection is linearised).
    observation_matrix : array_like, shape (m, 12)
        ``B``.
    sigma : array_like, shape (m,)
        Per-row noise standard deviation.
    measured : array_like of bool, shape (m,)
        Rows that were measured (finite); they must determine the state.

    Returns
    -------
    ndarray, shape (6, 6)
        ``T (B_k^T W B_k)^-1 T^T`` with ``T = blockdiag(J_proj, I3)``; ``omega`` is
        the left increment, ``R_fit = expm(S(omega)) R_mean``.
    """
    ok = np.asarray(measured, dtype=bool)
    b = np.asarray(observation_matrix, dtype=np.float64)[ok]
    w = 1.0 / np.asarray(sigma, dtype=np.float64)[ok] ** 2
    info = b.T @ (w[:, None] * b)
    cov12 = np.linalg.inv(info)
    t = np.zeros((6, 12))
    t[:3, :9] = _projection_jacobian(rotation)
    t[3:, 9:] = np.eye(3)
    cov = t @ cov12 @ t.T
    return 0.5 * (cov + cov.T)


def cv_transition(dt_s: float) -> NDArray[np.float64]:
    """Constant-velocity transition (12, 12) over ``dt_s``: ``[[I6, dt I6], [0, I6]]``."""
    f = np.eye(12)
    f[:6, 6:] = dt_s * np.eye(6)
    return f


def cv_process_noise(dt_s: float, psd: ArrayLike) -> NDArray[np.float64]:
    """Process noise (12, 12) of white acceleration with spectral densities ``psd`` (6,).

    Per parameter ``q [[dt^3/3, dt^2/2], [dt^2/2, dt]]`` (position, rate),
    the exact discretisation of the continuous white-noise-acceleration model.
    """
    q = np.diag(np.asarray(psd, dtype=np.float64).reshape(6))
    out = np.zeros((12, 12))
    out[:6, :6] = q * dt_s**3 / 3.0
    out[:6, 6:] = out[6:, :6] = q * dt_s**2 / 2.0
    out[6:, 6:] = q * dt_s
    return out


class KalmanCvEstimator(RtsSmoothing, ChartFilter):
    """Constant-velocity Kalman filter on the static fits.

    Parameters
    ----------
    params : KalmanCvParams, optional
        The parameters below as one object; keywords override its fields.
    accel_psd_rotation_rad2_s3 : float
        Spectral density of the white angular acceleration (rad^2/s^3): the
        angular rate's variance grows by this per second. Default 1e-3
        (about 1.8 deg/s of rate change in one second).
    accel_psd_translation_mm2_s3 : float
        Spectral density of the white linear acceleration (mm^2/s^3).
        Default 10 (about 3 mm/s of velocity change in one second).
    initial_rotation_var_rad2, initial_translation_var_mm2 : float
        Prior variance of each rotation-vector (rad^2) and translation (mm^2)
        component at the first sample; defaults (2 deg)^2 and (2 mm)^2.
    initial_rotation_rate_var_rad2_s2, initial_translation_rate_var_mm2_s2 : float
        Prior variance of each angular-rate ((rad/s)^2) and velocity
        ((mm/s)^2) component; defaults (5 deg/s)^2 and (5 mm/s)^2.
    recentre_deg : float or None
        Fold the rotation estimate into the reference beyond this angle
        (deg, in [0, 90]); 0 after every update, None never. Default 10.
    fit : {"affine", "rigid"}
        The fit each sample is reduced to: ``affine`` (default), the
        12-parameter fit where the sample is complete and the rigid fit
        (:mod:`~mrisim.estimators.rigid_fit`) where entries are missing;
        ``rigid``, the rigid fit everywhere.
    outlier_sigma : float or None
        Remove outlying points and vectors before the fit
        (:mod:`~mrisim.estimators.outliers`); None (default) off.

    Notes
    -----
    The prior at the first sample is the reference pose at rest (the true
    pose at t = 0 by the simulator's convention); every usable sample,
    the first included, is an update.
    """

    name = "kalman_cv"
    Params = KalmanCvParams
    _rotation_blocks = (0, 6)

    def __init__(self, params: KalmanCvParams | None = None, /, **overrides: object) -> None:
        self.params = KalmanCvParams.build(params, **overrides)
        p = self.params
        self._psd = np.array(
            [p.accel_psd_rotation_rad2_s3] * 3 + [p.accel_psd_translation_mm2_s3] * 3
        )
        variances = [
            p.initial_rotation_var_rad2,
            p.initial_translation_var_mm2,
            p.initial_rotation_rate_var_rad2_s2,
            p.initial_translation_rate_var_mm2_s2,
        ]
        self._p_init = np.diag(np.repeat(variances, 3))
        self._recentre_rad = p.recentre_rad
        self._setup: TrackerSetup | None = None
        self._reset_chart()

    def reset(self, setup: TrackerSetup) -> None:
        """Store the observation model; the prior is set at the first sample."""
        self._setup = setup
        self._b = setup.observation_matrix
        self._sigma = setup.noise_sigma
        self._reset_chart()
        kf = KalmanFilter(dim_x=12, dim_z=6)
        kf.x = np.zeros(12)
        kf.P = self._p_init.copy()
        kf.H = np.hstack([np.eye(6), np.zeros((6, 6))])
        self._kf = kf

    def update(self, sample: TrackerSample) -> None:
        """Predict to the sample's time, then update with its static fit if it has one."""
        kf = self._require_filter()
        if self._t_last_s is not None:
            dt_s = float(sample.t_s) - self._t_last_s
            if dt_s < -TIME_EPS_S:
                return
            if dt_s > TIME_EPS_S:
                kf.predict(F=cv_transition(dt_s), Q=cv_process_noise(dt_s, self._psd))
        self._t_last_s = float(sample.t_s)
        measurement = self._measure(np.asarray(sample.y, dtype=np.float64))
        if measurement is None:
            return
        z, r = measurement
        kf.update(z, R=r)
        kf.P = positive_definite(kf.P)
        self._maybe_recentre()

    def predict(self, t_s: float) -> Pose:
        """Pose expected at ``t_s``: constant-velocity extrapolation of the posterior, on copies."""
        kf = self._require_filter()
        if self._t_last_s is None:
            return Pose.identity()
        x = kf.x
        dt_s = float(t_s) - self._t_last_s
        if dt_s > TIME_EPS_S:
            x, _ = kf_predict(
                kf.x, kf.P, F=cv_transition(dt_s), Q=cv_process_noise(dt_s, self._psd)
            )
        return self._pose_of(x)

    def _rts_step(
        self, x: NDArray[np.float64], p: NDArray[np.float64], dt_s: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Constant-velocity prediction ``F x`` and gain ``P F^T (F P F^T + Q)^-1``."""
        if dt_s <= TIME_EPS_S:
            return x, np.eye(x.size)
        f = cv_transition(dt_s)
        p_prior = f @ p @ f.T + cv_process_noise(dt_s, self._psd)
        gain = np.linalg.solve(p_prior.T, (p @ f.T).T).T
        return f @ x, gain

    def _measure(
        self, y: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """Static fit ``z = [w; d]`` in the current chart, its covariance; None if undetermined.

        The 12-parameter fit (``fit: affine``) where the sample is complete,
        else the rigid fit with its Gauss-Newton covariance; outlying points
        and vectors are removed first when ``outlier_sigma`` is set.
        """
        setup, p = self._setup, self.params
        assert setup is not None
        rigid = None
        if p.outlier_sigma is not None:
            gated = gate_outliers(y, setup, p.outlier_sigma)
            y, rigid = gated.y, gated.fit
        ok = np.isfinite(y)
        if p.fit == "affine" and ok.all():
            x12 = least_squares_state(y, self._b, weights=1.0 / self._sigma)
            if x12 is None or not np.all(np.isfinite(x12)):
                return None
            r_fit = project_to_so3(x12[:9].reshape(3, 3, order="F"))
            d_fit = x12[9:]
            try:
                cov = static_fit_pose_covariance(r_fit, self._b, self._sigma, ok)
            except np.linalg.LinAlgError:
                return None
        else:
            if rigid is None and p.outlier_sigma is None:
                rigid = rigid_fit(y, setup.points_mm, setup.vectors, self._sigma)
            if rigid is None:
                return None
            r_fit, d_fit, cov = rigid.pose.rotation, rigid.pose.translation_mm, rigid.covariance
        w = Rotation.from_matrix(r_fit @ self._r_ref.T).as_rotvec()
        jinv = np.eye(6)
        jinv[:3, :3] = so3_left_jacobian_inverse(w)
        z = np.concatenate([w, d_fit])
        return z, jinv @ cov @ jinv.T
