"""The rigid 6-degree-of-freedom least-squares fit of one tracker sample.

The paper's static fit estimates the 12 entries of ``x = [vec(R); d]`` by
linear least squares and projects ``R`` to SO(3) afterwards. With 4 points and
2 vectors (18 rows) a few missing entries leave that fit nearly determined, and
its noise blows up. The rigid fit estimates only the 6 degrees of freedom of a
pose: it minimises

    sum_i w_i (y_i - [B x(R, d)]_i)^2      over R in SO(3), d in R^3,

over the measured rows ``i`` of one sample, with ``w_i = 1 / sigma_i^2``.

- **Closed form** (Horn 1987, J. Opt. Soc. Am. A 4:629; Kabsch 1976, Acta
  Cryst. A32:922, with weights). Over the points and vectors whose three
  coordinates are all measured, each with one weight (the mean of its rows'),
  the optimal translation is ``d = c - R c0`` (weighted centroids of the
  measured and reference points), and ``R`` is the nearest rotation to
  ``M = sum_i w_i (p_i - c)(p0_i - c0)^T + sum_j u_j v_j v0_j^T``
  (:func:`~mrisim.geometry.so3.project_to_so3`, the determinant fix included). This is
  the exact minimiser when every measured point and vector is complete and
  isotropically weighted.
- **Gauss-Newton refinement** otherwise (a point with a missing coordinate,
  different sigmas on the coordinates of one point): from the closed form
  (or the identity, when the complete entries do not determine a rotation),
  steps ``R <- expm(S(delta_w)) R``, ``d <- d + delta_d`` on the weighted normal
  equations of the measured rows, until the step is below 1e-12. The
  problem is tiny (6 unknowns, at most a few dozen rows) and smooth, so a
  generic solver (``scipy.optimize.least_squares``) would only add overhead
  to a call that runs once per sample in a real-time loop; hence the
  hand-written loop.

The fit is undetermined (None) when the measured rows do not fix all six
degrees of freedom: the information matrix ``J^T W J`` of the residuals at the
solution has a condition number above 1e12.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import project_to_so3

__all__ = ["RigidFit", "rigid_fit", "rigid_residuals"]

#: Largest condition number of the information matrix of a determined fit.
_MAX_CONDITION = 1e12
#: Gauss-Newton stops when the step's largest component is below this (rad, mm):
#: far below any tracker's noise, and reached in two or three steps.
_STEP_TOL = 1e-8
_MAX_GN = 20


@dataclass(frozen=True)
class RigidFit:
    """One sample's rigid least-squares pose.

    Attributes
    ----------
    pose : Pose
        The fitted rotation (in SO(3)) and translation (mm).
    information : ndarray, shape (6, 6)
        ``J^T W J`` of the measured rows at the solution, for the parameters
        ``[omega (rad); d (mm)]``, ``omega`` a left increment
        (``R = expm(S(omega)) R_fit``). Its inverse is the fit's covariance to
        first order when the rows' sigmas are right.
    residual : ndarray, shape (m,)
        ``y - B x(R, d)``, NaN where ``y`` is.
    iterations : int
        Gauss-Newton steps taken (0: the closed form was exact).
    """

    pose: Pose
    information: NDArray[np.float64]
    residual: NDArray[np.float64]
    iterations: int

    @cached_property
    def covariance(self) -> NDArray[np.float64]:
        """First-order covariance (6, 6) of ``[omega; d]``: the inverse information."""
        cov = np.linalg.inv(self.information)
        return 0.5 * (cov + cov.T)

    @property
    def state_vector(self) -> NDArray[np.float64]:
        """``x = [vec(R); d]`` (12,) of the fitted pose."""
        return self.pose.state_vector()


def _split(a: NDArray, n_points: int) -> tuple[NDArray, NDArray]:
    """Rows of a sample-shaped array as (N, 3) points and (M, 3) vectors."""
    return a[: 3 * n_points].reshape(-1, 3), a[3 * n_points :].reshape(-1, 3)


def _closed_form(
    p: NDArray, v: NDArray, p0: NDArray, v0: NDArray, wp: NDArray, wv: NDArray
) -> tuple[NDArray, NDArray] | None:
    """Weighted Horn/Kabsch over complete points ``p`` (n, 3) and vectors ``v`` (k, 3).

    Returns ``(R, d)``, or None when the entries do not determine a rotation
    (the cross-covariance has rank below 2).
    """
    m = np.zeros((3, 3))
    d_part = None
    if p.shape[0]:
        c = wp @ p / wp.sum()
        c0 = wp @ p0 / wp.sum()
        m += (p - c).T @ ((p0 - c0) * wp[:, None])
        d_part = (c, c0)
    if v.shape[0]:
        m += v.T @ (v0 * wv[:, None])
    s = np.linalg.svd(m, compute_uv=False)
    if not s[1] > 1e-9 * max(s[0], 1e-300):
        return None
    rot = project_to_so3(m)
    d = np.zeros(3) if d_part is None else d_part[0] - rot @ d_part[1]
    return rot, d


def _predict(rot: NDArray, d: NDArray, p0: NDArray, v0: NDArray) -> NDArray:
    """``B x(R, d)`` as one sample: ``[vec(R P0 + d); vec(R V0)]``."""
    return np.concatenate([(p0 @ rot.T + d).ravel(), (v0 @ rot.T).ravel()])


def _jacobian(rot: NDArray, p0: NDArray, v0: NDArray) -> NDArray:
    """Jacobian (m, 6) of :func:`_predict` in ``[omega (left increment); d]``.

    ``d(expm(S(omega)) R q) / d omega = -S(R q)`` at ``omega = 0``.
    """
    q = np.concatenate([p0, v0]) @ rot.T  # (N + M, 3): R q for every point and vector
    jac = np.zeros((q.shape[0], 3, 6))
    # -S(a) has rows [0, a_z, -a_y], [-a_z, 0, a_x], [a_y, -a_x, 0].
    flat = jac.reshape(q.shape[0], 18)
    flat[:, [1, 8, 12]] = q[:, [2, 0, 1]]
    flat[:, [2, 6, 13]] = -q[:, [1, 2, 0]]
    flat[: p0.shape[0], [3, 10, 17]] = 1.0
    return jac.reshape(-1, 6)


def _rotate(omega: NDArray, rot: NDArray) -> NDArray:
    """``expm(S(omega)) R`` by Rodrigues' formula (a Taylor series below 1e-8 rad)."""
    t2 = float(omega @ omega)
    a, b, c = omega
    s = np.array([[0.0, -c, b], [c, 0.0, -a], [-b, a, 0.0]])
    if t2 < 1e-16:
        k1, k2 = 1.0, 0.5
    else:
        t = np.sqrt(t2)
        k1, k2 = np.sin(t) / t, (1.0 - np.cos(t)) / t2
    return (np.eye(3) + k1 * s + k2 * (s @ s)) @ rot


def _determined(info: NDArray) -> bool:
    lam = np.linalg.eigvalsh(info)
    return bool(lam[0] > lam[-1] / _MAX_CONDITION and lam[-1] > 0)


def rigid_fit(
    y: ArrayLike,
    points_mm: ArrayLike,
    vectors: ArrayLike,
    sigma: ArrayLike,
    *,
    initial: Pose | None = None,
) -> RigidFit | None:
    """Weighted rigid least-squares pose of one sample over its measured rows.

    Parameters
    ----------
    y : array_like, shape (3N + 3M,)
        ``[vec(P); vec(V)]``, NaN for missing entries.
    points_mm : array_like, shape (3, N)
        Reference points ``P0`` (mm).
    vectors : array_like, shape (3, M)
        Reference orientation vectors ``V0``.
    sigma : array_like, shape (3N + 3M,)
        Per-row noise standard deviation (> 0); rows are weighted by
        ``1 / sigma^2``.
    initial : Pose, optional
        Start of the Gauss-Newton refinement when the complete points and
        vectors do not determine a rotation (default: the identity).

    Returns
    -------
    RigidFit or None
        None when the measured rows do not determine the pose.
    """
    y = np.asarray(y, dtype=np.float64).reshape(-1)
    p0 = np.asarray(points_mm, dtype=np.float64).reshape(3, -1).T
    v0 = np.asarray(vectors, dtype=np.float64).reshape(3, -1).T
    n_pts = p0.shape[0]
    w = 1.0 / np.asarray(sigma, dtype=np.float64).reshape(-1) ** 2
    ok = np.isfinite(y)
    if ok.sum() < 6:
        return None
    yp, yv = _split(y, n_pts)
    okp, okv = _split(ok, n_pts)
    wpr, wvr = _split(w, n_pts)
    full_p, full_v = okp.all(axis=1), okv.all(axis=1)
    wp, wv = wpr[full_p].mean(axis=1), wvr[full_v].mean(axis=1)
    start = _closed_form(yp[full_p], yv[full_v], p0[full_p], v0[full_v], wp, wv)
    exact = (
        start is not None
        and np.array_equal(okp.any(axis=1), full_p)
        and np.array_equal(okv.any(axis=1), full_v)
        and np.all(wpr[full_p] == wp[:, None])
        and np.all(wvr[full_v] == wv[:, None])
    )
    if start is None:
        base = Pose.identity() if initial is None else initial
        rot, d = np.array(base.rotation), np.array(base.translation_mm)
    else:
        rot, d = start
    iterations = 0
    y_ok, w_ok = y[ok], w[ok]
    while True:
        jac = _jacobian(rot, p0, v0)[ok]
        info = jac.T @ (jac * w_ok[:, None])
        if exact or iterations >= _MAX_GN:
            break
        res = y_ok - _predict(rot, d, p0, v0)[ok]
        try:
            step = np.linalg.solve(info, jac.T @ (w_ok * res))
        except np.linalg.LinAlgError:
            return None
        rot = _rotate(step[:3], rot)
        d = d + step[3:]
        iterations += 1
        if np.abs(step).max() < _STEP_TOL:
            jac = _jacobian(rot, p0, v0)[ok]
            info = jac.T @ (jac * w_ok[:, None])
            break
    if not (np.all(np.isfinite(info)) and _determined(info)):
        return None
    residual = np.full_like(y, np.nan)
    residual[ok] = y_ok - _predict(rot, d, p0, v0)[ok]
    return RigidFit(Pose(rot, d), info, residual, iterations)


def rigid_residuals(
    pose: Pose, y: ArrayLike, points_mm: ArrayLike, vectors: ArrayLike
) -> NDArray[np.float64]:
    """``y - B x(R, d)`` of a pose against a sample, NaN where ``y`` is."""
    y = np.asarray(y, dtype=np.float64).reshape(-1)
    p0 = np.asarray(points_mm, dtype=np.float64).reshape(3, -1).T
    v0 = np.asarray(vectors, dtype=np.float64).reshape(3, -1).T
    return y - _predict(pose.rotation, pose.translation_mm, p0, v0)
