"""scipy's Euler-angle and composition arithmetic on whole arrays of quaternions.

scipy's ``Rotation.from_euler``, ``Rotation.__mul__`` and ``as_rotvec`` loop
over the rotations one by one in compiled code, which is most of
``mrisim trace`` on a recording of millions of samples
(``docs/benchmarks.md``, ``bench_replay.py``). The functions here do the same
arithmetic, in the same order, as
numpy operations over all rows at once, so that their quaternions are those
of scipy bit for bit (``tests/motion/test_replay_fast.py`` checks it against
scipy on every call pattern used here):

- :func:`from_euler`: one elementary quaternion per axis (``cos(a/2)``,
  ``sin(a/2)``), composed left to right (intrinsic) or right to left
  (extrinsic), not normalised, as scipy's ``from_euler``;
- :func:`compose`: scipy's quaternion product, then its normalisation
  (``Rotation(q, normalize=True)``), as ``p * q``;
- :func:`as_rotvec`: the sign making ``w >= 0``, the angle ``2 atan2(|v|, w)``
  and scipy's scale (its Taylor series below 1e-3 rad), as ``as_rotvec()``.

Quaternions are scalar-last ``(x, y, z, w)``, as scipy stores them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

__all__ = ["from_euler", "compose", "as_rotvec"]


#: A quaternion as its four component arrays ``(x, y, z, w)`` (contiguous, broadcastable).
Components = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray]


def _components(quat: NDArray[np.float64]) -> Components:
    return tuple(np.ascontiguousarray(quat[:, k]) for k in range(4))


def _elementary(axis: int, angles_rad: NDArray[np.float64]) -> Components:
    parts = [np.zeros(angles_rad.size) for _ in range(3)]
    parts[axis] = np.sin(angles_rad / 2.0)
    return (*parts, np.cos(angles_rad / 2.0))


def _product(p: Components, q: Components) -> Components:
    """scipy's ``_compose_quat``, term by term in its order."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    cross = (py * qz - pz * qy, pz * qx - px * qz, px * qy - py * qx)
    return (
        pw * qx + qw * px + cross[0],
        pw * qy + qw * py + cross[1],
        pw * qz + qw * pz + cross[2],
        pw * qw - px * qx - py * qy - pz * qz,
    )


def from_euler(seq: str, angles: NDArray[np.float64], *, degrees: bool) -> Rotation:
    """``Rotation.from_euler(seq, angles, degrees=degrees)`` for angles of shape (n, 3)."""
    angles = np.asarray(angles, dtype=np.float64).reshape(-1, 3)
    if not (len(seq) == 3 and set(seq.lower()) <= set("xyz") and (seq.islower() or seq.isupper())):
        raise ValueError(f"seq: three of x, y, z, all lower or all upper case; got {seq!r}")
    rad = np.deg2rad(angles) if degrees else angles
    axes = ["xyz".index(c) for c in seq.lower()]
    quat = _elementary(axes[0], rad[:, 0])
    for k in (1, 2):
        step = _elementary(axes[k], rad[:, k])
        quat = _product(quat, step) if seq.isupper() else _product(step, quat)
    return Rotation(np.stack(quat, axis=-1), normalize=False, copy=False)


def compose(p: Rotation, q: Rotation) -> Rotation:
    """``p * q`` (``p`` a single rotation or as many as ``q``)."""
    x, y, z, w = _product(
        _components(np.atleast_2d(p.as_quat(canonical=False))),
        _components(np.atleast_2d(q.as_quat(canonical=False))),
    )
    norm = np.sqrt(x * x + y * y + z * z + w * w)
    return Rotation(np.stack([x, y, z, w], axis=-1) / norm[:, None], normalize=False, copy=False)


def as_rotvec(rotations: Rotation) -> NDArray[np.float64]:
    """``rotations.as_rotvec()`` (radians), shape (n, 3)."""
    quat = np.atleast_2d(rotations.as_quat(canonical=False))
    quat = np.where(quat[:, 3:4] < 0, -quat, quat)  # w >= 0: angles in [0, pi]
    vec_norm = np.sqrt(quat[:, 0] * quat[:, 0] + quat[:, 1] * quat[:, 1] + quat[:, 2] * quat[:, 2])
    angle = 2 * np.arctan2(vec_norm, quat[:, 3])
    angle2 = angle * angle
    small = angle <= 1e-3
    with np.errstate(invalid="ignore", divide="ignore"):  # the large-angle branch at 0
        large = angle / np.sin(angle / 2)
    scale = np.where(small, 2 + angle2 / 12 + 7 * angle2 * angle2 / 2880, large)
    return scale[:, None] * quat[:, :3]
