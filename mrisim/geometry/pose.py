"""Rigid poses: rotation in SO(3) and translation in mm.

Conventions (``docs/conventions.md``): the object moves, the scanner frame does
not. A point ``r`` of the object at the reference pose is at ``R r + d`` at
pose ``(R, d)``. The state vector of a pose is ``x = [vec(R) column-major (9);
d (3)]``, the variable of the tracker observation model ``y = B x``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from mrisim.geometry.so3 import in_plane_angle_rad, project_to_so3

__all__ = ["Pose", "RigidMotion"]


@dataclass(frozen=True)
class Pose:
    """A rigid pose relative to the reference pose at t = 0.

    Attributes
    ----------
    rotation : ndarray, shape (3, 3)
        Rotation matrix in SO(3).
    translation_mm : ndarray, shape (3,)
        Translation in mm.
    """

    rotation: NDArray[np.float64]
    translation_mm: NDArray[np.float64]

    def __post_init__(self) -> None:
        r = np.array(self.rotation, dtype=np.float64).reshape(3, 3)
        d = np.array(self.translation_mm, dtype=np.float64).reshape(3)
        r.setflags(write=False)
        d.setflags(write=False)
        object.__setattr__(self, "rotation", r)
        object.__setattr__(self, "translation_mm", d)

    @classmethod
    def identity(cls) -> Pose:
        """The reference pose: no rotation, no translation."""
        return cls(np.eye(3), np.zeros(3))

    @classmethod
    def from_euler_deg(cls, rot_deg: ArrayLike, translation_mm: ArrayLike) -> Pose:
        """Pose from extrinsic x-y-z Euler angles (degrees) and a translation (mm).

        ``rot_deg = (rx, ry, rz)`` are rotations about the scanner's x, y and z
        axes applied in that order (``R = Rz Ry Rx``); for small angles they are
        the rotation vector's components.
        """
        r = Rotation.from_euler("xyz", np.asarray(rot_deg, dtype=np.float64), degrees=True)
        return cls(r.as_matrix(), translation_mm)

    @classmethod
    def from_state_vector(cls, x: ArrayLike) -> Pose:
        """Pose from ``x = [vec(R) column-major; d]``, projecting R to SO(3)."""
        v = np.asarray(x, dtype=np.float64).reshape(12)
        rot = project_to_so3(v[:9].reshape(3, 3, order="F"))
        d = v[9:] if np.all(np.isfinite(v[9:])) else np.zeros(3)
        return cls(rot, d)

    def state_vector(self) -> NDArray[np.float64]:
        """``x = [vec(R) column-major (9); d (3)]``, shape (12,)."""
        return np.concatenate([self.rotation.reshape(9, order="F"), self.translation_mm])

    @property
    def in_plane_angle_rad(self) -> float:
        """In-plane rotation ``atan2(R[1, 0], R[0, 0])`` in rad."""
        return in_plane_angle_rad(self.rotation)

    @property
    def in_plane_translation_mm(self) -> NDArray[np.float64]:
        """In-plane translation ``d[:2]`` in mm."""
        return self.translation_mm[:2]

    def apply(self, points_mm: ArrayLike) -> NDArray[np.float64]:
        """Move points (3 x N, reference pose) to this pose: ``R P + d``."""
        p = np.asarray(points_mm, dtype=np.float64)
        return self.rotation @ p + self.translation_mm[:, None]


class RigidMotion(Protocol):
    """Ground-truth rigid motion of the object, evaluated at any times."""

    def rotations_translations(
        self, t_s: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Rotations (n, 3, 3) and translations (n, 3) in mm at times ``t_s`` (n,)."""
        ...
