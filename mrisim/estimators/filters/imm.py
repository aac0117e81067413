"""Interacting multiple models: a still head, a moving one, mixed by their likelihoods.

Each sample is reduced to a pose by the fit that ``fit`` names, as in
:mod:`~mrisim.estimators.filters.kalman_cv` (by default here the rigid fit;
``fit: affine``, the 12-parameter fit of a complete sample and the rigid fit
of a partial one), with the fit's covariance propagated from the tracker
noise, expressed as ``z = [w (rad); d (mm)]`` in the local rotation chart.
Linear Kalman filters (filterpy's :class:`~filterpy.kalman.KalmanFilter`),
one per model, track a common state

    x = [w; d; dw/dt; dd/dt]                       (models still, cv)
    x = [w; d; dw/dt; dd/dt; d2w/dt2; d2d/dt2]      (with ca)

under their own dynamics:

- ``still``: a random walk of the pose (white pose velocity of spectral
  density ``still_psd_*``), its rates held at zero;
- ``cv``: constant velocity driven by white acceleration (``accel_psd_*``,
  the continuous Wiener-process-acceleration model of ``kalman_cv``), its
  accelerations held at zero;
- ``ca``: constant acceleration driven by white jerk (``jerk_psd_*``).

filterpy's :class:`~filterpy.kalman.IMMEstimator` mixes them (Blom and
Bar-Shalom's IMM: mixing, model-matched prediction and update, mode
probabilities from the measurement likelihoods, combination). The mode
switches follow a continuous-time Markov chain: the head leaves the still
model at the rate ``1 / still_dwell_s`` and a movement model at the rate
``1 / moving_dwell_s``, split evenly over the other models; over a step
``dt`` the transition matrix is ``expm(G dt)``, so the probabilities are in
physical units and do not depend on the tracker's rate.

Time. A sample that does not determine the pose only advances time: the IMM's
next predict step spans both periods (one mixing instead of two). The
posterior is held at the last usable sample; ``predict(t_s)`` runs one IMM
predict step to ``t_s`` on the means (the mixed initial conditions, each
model's transition, the predicted mode probabilities), leaving the filters
untouched. Re-centring of the rotation chart works as for the other filters
(:mod:`~mrisim.estimators.filters.chart`), for every model at once.

filterpy's IMM weights the mode probabilities by each model's likelihood,
which it clamps to the smallest float where ``exp`` underflows: for a
measurement every model finds very unlikely (a jump of the head) the clamped
likelihoods are equal and the probabilities fall back to their prior. The
mode probabilities are therefore always recomputed from the models'
log-likelihoods, normalised in the log domain.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from filterpy.kalman import IMMEstimator, KalmanFilter
from numpy.typing import NDArray
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from mrisim.estimators.filters.chart import TIME_EPS_S, positive_definite
from mrisim.estimators.filters.kalman_cv import KalmanCvEstimator, cv_process_noise
from mrisim.estimators.filters.params import ImmParams
from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import recentre_transform, rotation_from_local
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = [
    "ImmEstimator",
    "model_transition",
    "model_process_noise",
    "mode_generator",
    "still_noise_scale",
]


def model_transition(model: str, dt_s: float, n_state: int) -> NDArray[np.float64]:
    """Transition matrix of one model over ``dt_s`` on the common state (6 k parameters).

    ``still`` keeps the pose and zeroes the rates; ``cv`` is
    ``[[I, dt I], [0, I]]`` on pose and rate and zeroes the accelerations;
    ``ca`` adds ``dt^2/2`` and ``dt`` for the acceleration.
    """
    f = np.zeros((n_state, n_state))
    f[:6, :6] = np.eye(6)
    if model == "still":
        return f
    f[6:12, 6:12] = np.eye(6)
    f[:6, 6:12] = dt_s * np.eye(6)
    if model == "ca":
        f[12:18, 12:18] = np.eye(6)
        f[6:12, 12:18] = dt_s * np.eye(6)
        f[:6, 12:18] = 0.5 * dt_s**2 * np.eye(6)
    return f


def _jerk_process_noise(dt_s: float, psd: NDArray[np.float64]) -> NDArray[np.float64]:
    """Process noise (18, 18) of white jerk: ``q [[dt^5/20, dt^4/8, dt^3/6], ..., [.., dt]]``."""
    blocks = np.array(
        [
            [dt_s**5 / 20.0, dt_s**4 / 8.0, dt_s**3 / 6.0],
            [dt_s**4 / 8.0, dt_s**3 / 3.0, dt_s**2 / 2.0],
            [dt_s**3 / 6.0, dt_s**2 / 2.0, dt_s],
        ]
    )
    return np.kron(blocks, np.diag(psd))


def model_process_noise(
    model: str, dt_s: float, n_state: int, psd: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Process noise of one model over ``dt_s``; ``psd`` (6,) is that model's spectral density.

    ``still``: ``psd dt`` on the pose (a Wiener process); ``cv``: the white
    acceleration model (:func:`~mrisim.estimators.filters.kalman_cv.cv_process_noise`);
    ``ca``: the white jerk model.
    """
    q = np.zeros((n_state, n_state))
    if model == "still":
        q[:6, :6] = np.diag(psd) * dt_s
    elif model == "cv":
        q[:12, :12] = cv_process_noise(dt_s, psd)
    else:
        q[:18, :18] = _jerk_process_noise(dt_s, psd)
    return q


def mode_generator(
    models: tuple[str, ...], still_dwell_s: float, moving_dwell_s: float
) -> NDArray[np.float64]:
    """Generator ``G`` (rows sum to 0) of the mode chain; ``expm(G dt)[i, j]`` is P(i -> j)."""
    n = len(models)
    g = np.zeros((n, n))
    for i, m in enumerate(models):
        rate = 1.0 / (still_dwell_s if m == "still" else moving_dwell_s)
        g[i, :] = rate / (n - 1)
        g[i, i] = -rate
    return g


@lru_cache(maxsize=64)
def _mode_transition(g_key: tuple[float, ...], n: int, dt_key: float) -> NDArray[np.float64]:
    m = expm(np.array(g_key).reshape(n, n) * dt_key)
    m = np.clip(m, 0.0, 1.0)
    return m / m.sum(axis=1, keepdims=True)


#: The noise the still densities are given for: the paper's tracker (points mm, vectors).
REFERENCE_SIGMA_POINTS_MM, REFERENCE_SIGMA_VECTORS = 0.1, 0.01


def still_noise_scale(setup: TrackerSetup) -> NDArray[np.float64]:
    """Ratio (2,) of the static fit's mean variance of the rotation entries and of the
    translation under the tracker's noise to that under the reference noise, same geometry.

    A random walk's steady-state Kalman gain depends on its density over the
    measurement variance: scaling the density with the fit's variance keeps the
    still model's memory (in seconds) what it is for the paper's tracker, so a
    tracker with 20 times less noise is averaged as long and 20 times less noise
    remains. Exactly 1 for a tracker with the reference noise.
    """
    ref = np.concatenate(
        [
            np.full(3 * setup.n_points, REFERENCE_SIGMA_POINTS_MM),
            np.full(3 * setup.n_vectors, REFERENCE_SIGMA_VECTORS),
        ]
    )
    sigma = np.asarray(setup.noise_sigma)
    if np.array_equal(sigma, ref):
        return np.ones(2)

    def variances(s: NDArray[np.float64]) -> NDArray[np.float64]:
        bw = setup.observation_matrix / s[:, None]
        cov = np.linalg.pinv(bw.T @ bw)
        return np.array([np.trace(cov[:9, :9]) / 9.0, np.trace(cov[9:, 9:]) / 3.0])

    return variances(sigma) / variances(ref)


class ImmEstimator(KalmanCvEstimator):
    """IMM of a still and a moving head on the static fits (filterpy's IMMEstimator).

    Parameters
    ----------
    params : ImmParams, optional
        The parameters below as one object; keywords override its fields.
    models : list of {"still", "cv", "ca"}
        The models mixed; default ``[still, cv]``.
    still_psd_rotation_rad2_s, still_psd_translation_mm2_s : float
        Random-walk spectral densities of the still model (rad^2/s, mm^2/s), for a
        tracker with the paper's noise.
    still_psd_scaling : {"noise", "absolute"}
        ``noise`` (default): the densities scaled with the tracker's noise
        (:func:`still_noise_scale`); ``absolute``: as given.
    accel_psd_rotation_rad2_s3, accel_psd_translation_mm2_s3 : float
        White-acceleration spectral densities of the cv model.
    jerk_psd_rotation_rad2_s5, jerk_psd_translation_mm2_s5 : float
        White-jerk spectral densities of the ca model.
    still_dwell_s, moving_dwell_s : float
        Mean time in the still model and in a movement model (s).
    initial_still_probability : float
        Probability of the still model at the first sample (the rest is
        split evenly over the movement models).
    initial_*_var_*, recentre_deg, fit, outlier_sigma
        As for ``kalman_cv``; ``initial_*_accel_var_*`` are the ca model's
        acceleration priors.
    """

    name = "imm"
    Params = ImmParams
    #: No smoother of its own: an IMM smoother mixes one backward pass per model
    #: (not built here), and the constant-velocity RTS step it would inherit
    #: ignores the other models; the retrospective correction uses the generic one.
    smooth = None

    def __init__(self, params: ImmParams | None = None, /, **overrides: object) -> None:
        self.params = p = ImmParams.build(params, **overrides)
        self._models = tuple(p.models)
        self._n = 6 * (3 if "ca" in self._models else 2)
        self._rotation_blocks = tuple(range(0, self._n, 6))  # w, dw/dt (, d2w/dt2)
        psd = {
            "still": [p.still_psd_rotation_rad2_s] * 3 + [p.still_psd_translation_mm2_s] * 3,
            "cv": [p.accel_psd_rotation_rad2_s3] * 3 + [p.accel_psd_translation_mm2_s3] * 3,
            "ca": [p.jerk_psd_rotation_rad2_s5] * 3 + [p.jerk_psd_translation_mm2_s5] * 3,
        }
        self._psd = {m: np.array(psd[m]) for m in self._models}
        self._still_psd = self._psd["still"].copy()
        variances = [
            p.initial_rotation_var_rad2,
            p.initial_translation_var_mm2,
            p.initial_rotation_rate_var_rad2_s2,
            p.initial_translation_rate_var_mm2_s2,
            p.initial_rotation_accel_var_rad2_s4,
            p.initial_translation_accel_var_mm2_s4,
        ][: self._n // 3]
        self._p_init = np.diag(np.repeat(variances, 3))
        g = mode_generator(self._models, p.still_dwell_s, p.moving_dwell_s)
        self._g_key = tuple(float(v) for v in g.ravel())
        n_moving = len(self._models) - 1
        still = p.initial_still_probability
        self._mu0 = np.array([still] + [(1.0 - still) / n_moving] * n_moving)
        self._recentre_rad = p.recentre_rad
        self._setup: TrackerSetup | None = None
        self._reset_chart()
        self._imm: IMMEstimator | None = None

    # -- model pieces ------------------------------------------------------------

    def mode_transition(self, dt_s: float) -> NDArray[np.float64]:
        """Mode transition matrix over ``dt_s``: ``expm(G dt)``, rows summing to one."""
        return _mode_transition(self._g_key, len(self._models), round(float(dt_s), 12))

    @property
    def mode_probabilities(self) -> NDArray[np.float64]:
        """Posterior probability of each model, in the order of ``models``."""
        imm = self._require_imm()
        return imm.mu.copy()

    def _require_imm(self) -> IMMEstimator:
        if self._imm is None:
            raise RuntimeError("reset(setup) must be called before update() or predict()")
        return self._imm

    def _set_dynamics(self, dt_s: float) -> None:
        imm = self._require_imm()
        for model, f in zip(self._models, imm.filters, strict=True):
            f.F = model_transition(model, dt_s, self._n)
            f.Q = model_process_noise(model, dt_s, self._n, self._psd[model])
        imm.M = self.mode_transition(dt_s)
        imm._compute_mixing_probabilities()  # cbar and omega with this step's M

    # -- contract ----------------------------------------------------------------

    def reset(self, setup: TrackerSetup) -> None:
        """Store the observation model; every model starts at the reference pose at rest.

        With ``still_psd_scaling: noise`` the still model's densities are scaled
        by :func:`still_noise_scale` of the tracker.
        """
        self._setup = setup
        if "still" in self._psd:
            self._psd["still"] = self._still_psd * (
                np.repeat(still_noise_scale(setup), 3)
                if self.params.still_psd_scaling == "noise"
                else 1.0
            )
        self._b = setup.observation_matrix
        self._sigma = setup.noise_sigma
        self._reset_chart()
        filters = []
        for _ in self._models:
            f = KalmanFilter(dim_x=self._n, dim_z=6)
            f.x = np.zeros(self._n)
            f.P = self._p_init.copy()
            f.H = np.hstack([np.eye(6), np.zeros((6, self._n - 6))])
            filters.append(f)
        m0 = self.mode_transition(setup.period_s)
        self._imm = IMMEstimator(filters, self._mu0.copy(), m0)
        self._kf = self._imm  # the chart base's "filter": x and P of the combination
        self._t_newest_s: float | None = None

    def update(self, sample: TrackerSample) -> None:
        """One IMM cycle (mixing, prediction over the time since the last fit, update)."""
        imm = self._require_imm()
        t_s = float(sample.t_s)
        if self._t_newest_s is not None and t_s - self._t_newest_s < -TIME_EPS_S:
            return
        self._t_newest_s = t_s
        measurement = self._measure(np.asarray(sample.y, dtype=np.float64))
        if measurement is None:
            return
        if self._t_last_s is not None and t_s - self._t_last_s > TIME_EPS_S:
            self._set_dynamics(t_s - self._t_last_s)
            imm.predict()
        self._t_last_s = t_s
        z, r = measurement
        for f in imm.filters:
            f.R = r
        cbar = imm.cbar.copy()  # this step's prior mode probabilities (update replaces them)
        with np.errstate(divide="ignore", invalid="ignore", under="ignore"):
            imm.update(z)
        self._mode_probabilities_from_log_likelihoods(cbar)  # filterpy's clamp, above
        for f in imm.filters:
            f.P = positive_definite(f.P)
        self._recentre_models()

    def predict(self, t_s: float) -> Pose:
        """Pose expected at ``t_s``: one IMM predict step of the means, on copies."""
        imm = self._require_imm()
        if self._t_last_s is None:
            return Pose.identity()
        dt_s = float(t_s) - self._t_last_s
        if dt_s <= TIME_EPS_S:
            return self._pose_of(imm.x)
        m = self.mode_transition(dt_s)
        cbar = imm.mu @ m
        omega = m * imm.mu[:, None] / np.where(cbar > 0, cbar, 1.0)[None, :]
        xs = np.array([f.x for f in imm.filters])
        x = np.zeros(self._n)
        for j, model in enumerate(self._models):
            x0 = omega[:, j] @ xs
            x += cbar[j] * (model_transition(model, dt_s, self._n) @ x0)
        return self._pose_of(x)

    # -- internals -----------------------------------------------------------------

    def _mode_probabilities_from_log_likelihoods(self, cbar: NDArray[np.float64]) -> None:
        """Mode probabilities ``cbar_j L_j`` normalised in the log domain (no underflow)."""
        imm = self._require_imm()
        ll = np.array([f.log_likelihood for f in imm.filters], dtype=np.float64)
        ll = np.where(np.isfinite(ll), ll, -np.inf)
        if not np.isfinite(ll).any():
            mu = cbar.copy()
        else:
            mu = cbar * np.exp(ll - ll.max())
        imm.mu = mu / mu.sum()
        imm._compute_mixing_probabilities()
        imm._compute_state_estimate()

    def _recentre_models(self) -> None:
        """Fold the combined rotation into ``R_ref``; move every model into the new chart."""
        imm = self._require_imm()
        w = imm.x[:3].copy()
        if np.linalg.norm(w) <= self._recentre_rad or not np.any(w):
            return
        t = recentre_transform(w, self._n, self._rotation_blocks)
        shift = Rotation.from_rotvec(w).inv()
        for f in imm.filters:
            x = t @ f.x
            x[:3] = (Rotation.from_rotvec(f.x[:3]) * shift).as_rotvec()
            f.x = x
            p = t @ f.P @ t.T
            f.P = 0.5 * (p + p.T)
        self._r_ref = rotation_from_local(w, self._r_ref)
        imm._compute_state_estimate()
