"""What the Kalman filters share: a state on a local rotation chart, re-centred as it moves.

Both filters keep the rotation as a local rotation vector ``w`` (rad) with
``R = expm(S(w)) R_ref``. Whenever the posterior's ``|w|`` exceeds the
threshold, ``w`` is folded into the reference, ``R_ref <- expm(S(w)) R_ref``,
and reset to zero; the covariance is transported to the new chart with the
SO(3) left Jacobian ``J_l(w)`` (``expm(S(w + delta)) = expm(S(J_l(w) delta))
expm(S(w))`` to first order), applied to every block of the state that lives
in the chart (the rotation vector, and the angular rate if there is one). For
motion below the threshold nothing changes; above it, ``w`` stays small and
the estimate is a rotation for any motion.

The filter object (filterpy's) holds the posterior at the newest sample's
time, :attr:`ChartFilter._t_last_s`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import recentre_transform, rotation_from_local

__all__ = ["ChartFilter", "TIME_EPS_S", "positive_definite"]

#: Tolerance (s) below which two sample times count as the same instant.
TIME_EPS_S = 1e-12


def positive_definite(p: NDArray[np.float64], *, floor: float = 1e-12) -> NDArray[np.float64]:
    """``p`` symmetrised; if an eigenvalue is below ``floor`` times the largest, raised to it.

    A covariance update ``P - K S K^T`` with a very precise measurement (a
    noise-free tracker) cancels to rounding and can leave ``P`` with a tiny
    negative eigenvalue, which the next sigma points' Cholesky factor refuses. A
    positive-definite ``P`` is returned as it was (only symmetrised).
    """
    sym = 0.5 * (p + p.T)
    eigvals, eigvecs = np.linalg.eigh(sym)
    least = floor * max(float(eigvals[-1]), np.finfo(float).tiny)
    if eigvals[0] >= least:
        return sym
    return (eigvecs * np.maximum(eigvals, least)) @ eigvecs.T


class ChartFilter:
    """Base of the filters: the chart, the newest sample time and the last good pose.

    Subclasses set :attr:`_rotation_blocks` (start indices of the state's
    3-vectors that live in the chart) and create ``self._kf`` (a filterpy
    filter with ``x`` and ``P``) in ``reset``, after calling
    :meth:`_reset_chart`.
    """

    _rotation_blocks: tuple[int, ...] = (0,)
    _recentre_rad: float = float("inf")

    def _reset_chart(self) -> None:
        self._kf: Any = None
        self._r_ref = np.eye(3)
        self._t_last_s: float | None = None
        self._last_pose = Pose.identity()

    def _require_filter(self) -> Any:
        if getattr(self, "_kf", None) is None:
            raise RuntimeError("reset(setup) must be called before update() or predict()")
        return self._kf

    def _pose_of(self, x: NDArray[np.float64]) -> Pose:
        """The pose of a state ``[w; d; ...]`` in the chart; the last good one if not finite."""
        if np.all(np.isfinite(x[:6])):
            self._last_pose = Pose(rotation_from_local(x[:3], self._r_ref), x[3:6])
        return self._last_pose

    def _maybe_recentre(self) -> None:
        """Fold ``w`` into ``R_ref`` and transport mean and covariance when ``|w|`` is too large."""
        kf = self._require_filter()
        w = kf.x[:3].copy()
        if np.linalg.norm(w) <= self._recentre_rad or not np.any(w):
            return
        t = recentre_transform(w, kf.x.size, self._rotation_blocks)
        self._r_ref = rotation_from_local(w, self._r_ref)
        x = t @ kf.x
        x[:3] = 0.0
        kf.x = x
        p = t @ kf.P @ t.T
        kf.P = 0.5 * (p + p.T)

    @property
    def last_sample_time_s(self) -> float | None:
        """Time of the newest sample taken (s); None before the first."""
        return self._t_last_s

    def _rts_step(
        self, x: NDArray[np.float64], p: NDArray[np.float64], dt_s: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The prediction over ``dt_s`` from ``(x, P)`` and the RTS smoother gain.

        Used by :mod:`mrisim.estimators.filters.smoother`; each filter gives its own.
        """
        raise NotImplementedError

    @property
    def state(self) -> NDArray[np.float64]:
        """Posterior mean at the newest sample, in the current chart (``w`` first, rad)."""
        return self._require_filter().x.copy()

    @property
    def covariance(self) -> NDArray[np.float64]:
        """Posterior covariance of :attr:`state`."""
        return self._require_filter().P.copy()

    @property
    def reference_rotation(self) -> NDArray[np.float64]:
        """``R_ref`` of the current chart, ``R = expm(S(w)) R_ref``."""
        return self._r_ref.copy()
