"""The rotation group SO(3): projection, angles, skew matrices, the left Jacobian.

Rotations are 3x3 matrices acting on column vectors. A rotation vector ``w``
(rad) names the rotation ``expm(S(w))`` about ``w / |w|`` by ``|w|``, with
``S(w)`` the skew matrix of ``w`` (``S(w) v = w x v``). scipy's
:class:`~scipy.spatial.transform.Rotation` does the conversions; what it does
not provide (the projection of an arbitrary matrix, the left Jacobian) is
written here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

__all__ = [
    "project_to_so3",
    "is_rotation",
    "rotation_angle_deg",
    "relative_angles_deg",
    "in_plane_angle_rad",
    "skew",
    "rotation_from_local",
    "so3_left_jacobian",
    "so3_left_jacobian_inverse",
    "recentre_transform",
]


def project_to_so3(matrix: ArrayLike) -> NDArray[np.float64]:
    """Nearest rotation to a 3x3 matrix in the Frobenius norm (Kabsch).

    Parameters
    ----------
    matrix : array_like, shape (3, 3)
        Any real matrix, e.g. the linear least-squares estimate of ``R``.

    Returns
    -------
    ndarray, shape (3, 3)
        ``U diag(1, 1, det(U V^T)) V^T`` from the SVD ``matrix = U S V^T``; the
        determinant fix makes the result a proper rotation (det = +1), never a
        reflection. A non-finite input returns the identity.
    """
    m = np.asarray(matrix, dtype=np.float64).reshape(3, 3)
    if not np.all(np.isfinite(m)):
        return np.eye(3)
    u, _, vt = np.linalg.svd(m)
    sign = np.sign(np.linalg.det(u @ vt)) or 1.0
    return u @ np.diag([1.0, 1.0, sign]) @ vt


def is_rotation(matrix: ArrayLike, *, atol: float = 1e-6) -> bool:
    """Whether ``matrix`` is a finite 3x3 rotation (orthonormal, det +1) to ``atol``."""
    r = np.asarray(matrix, dtype=np.float64)
    return bool(
        r.shape == (3, 3)
        and np.all(np.isfinite(r))
        and np.allclose(r.T @ r, np.eye(3), atol=atol)
        and np.linalg.det(r) > 0
    )


def rotation_angle_deg(r_a: ArrayLike, r_b: ArrayLike) -> float:
    """Angle of the relative rotation ``r_a^T r_b`` in degrees, in [0, 180]."""
    rel = np.asarray(r_a, dtype=np.float64).T @ np.asarray(r_b, dtype=np.float64)
    return float(np.degrees(Rotation.from_matrix(rel).magnitude()))


def relative_angles_deg(
    r_a: ArrayLike, r_b: ArrayLike, *, assume_valid: bool = False
) -> NDArray[np.float64]:
    """Angles of ``r_a[i]^T r_b[i]`` (deg) for stacks of rotations, shape (n,).

    The rotation vector's norm, not arccos of the trace: arccos loses half the
    digits near zero, where the errors of interest are. ``assume_valid``: the
    inputs are rotations to rounding (scipy's orthogonality check is skipped).
    """
    rel = np.einsum("nji,njk->nik", np.asarray(r_a), np.asarray(r_b))
    return np.degrees(Rotation.from_matrix(rel, assume_valid=assume_valid).magnitude())


def in_plane_angle_rad(rotation: ArrayLike) -> float:
    """In-plane rotation angle ``atan2(R[1, 0], R[0, 0])`` (rad) of the planar model."""
    r = np.asarray(rotation, dtype=np.float64)
    return float(np.arctan2(r[1, 0], r[0, 0]))


def skew(w: ArrayLike) -> NDArray[np.float64]:
    """Skew-symmetric matrix ``S(w)`` with ``S(w) v = w x v``."""
    a, b, c = np.asarray(w, dtype=np.float64).reshape(3)
    return np.array([[0.0, -c, b], [c, 0.0, -a], [-b, a, 0.0]])


def rotation_from_local(w: ArrayLike, r_ref: ArrayLike) -> NDArray[np.float64]:
    """Rotation ``expm(S(w)) R_ref`` of the local rotation vector ``w`` (rad)."""
    return Rotation.from_rotvec(np.asarray(w, dtype=np.float64)).as_matrix() @ r_ref


def so3_left_jacobian(w: ArrayLike) -> NDArray[np.float64]:
    """Left Jacobian of SO(3), ``expm(S(w + delta)) ~ expm(S(J_l(w) delta)) expm(S(w))``.

    ``J_l(w) = I + (1 - cos t) / t^2 S + (t - sin t) / t^3 S^2`` with ``t = |w|``
    (rad); a Taylor series below 1e-6 rad.
    """
    w = np.asarray(w, dtype=np.float64).reshape(3)
    s = skew(w)
    t = float(np.linalg.norm(w))
    if t < 1e-6:
        return np.eye(3) + s / 2.0 + s @ s / 6.0
    return np.eye(3) + (1.0 - np.cos(t)) / t**2 * s + (t - np.sin(t)) / t**3 * (s @ s)


def so3_left_jacobian_inverse(w: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`so3_left_jacobian` (maps a left increment to a change of ``w``)."""
    return np.linalg.inv(so3_left_jacobian(w))


def recentre_transform(
    w: ArrayLike, n_state: int, rotation_blocks: tuple[int, ...]
) -> NDArray[np.float64]:
    """Linear map of a state's deviations into the chart centred at ``expm(S(w)) R_ref``.

    Parameters
    ----------
    w : array_like, shape (3,)
        Local rotation vector (rad) being folded into the reference.
    n_state : int
        State dimension.
    rotation_blocks : tuple of int
        Start indices of the 3-vectors that live in the rotation chart (the
        rotation vector, and an angular rate if the state has one).

    Returns
    -------
    ndarray, shape (n_state, n_state)
        ``T`` with ``J_l(w)`` on the given diagonal blocks and the identity
        elsewhere; the covariance transforms as ``T P T^T``.
    """
    t = np.eye(n_state)
    jac = so3_left_jacobian(w)
    for i in rotation_blocks:
        t[i : i + 3, i : i + 3] = jac
    return t
