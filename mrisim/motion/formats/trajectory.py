"""A recording as a continuous rigid trajectory: interpolation, reference pose, scale.

:class:`RecordedTrajectory` evaluates a :class:`~mrisim.motion.formats.Recording`
at any time, exactly as rigid transforms (rotations are composed, never
Euler angles added):

1. The samples are first taken relative to the first sample,
   ``T'_i = T_i T_0^-1`` (small rotations, so that the interpolation below
   works in a chart near the identity).
2. Between samples ``T'`` is interpolated: ``linear`` is the geodesic
   (``scipy.spatial.transform.Slerp``) for the rotation and linear for the
   translation; ``pchip`` is a monotone piecewise-cubic Hermite
   interpolation (``PchipInterpolator``) of the rotation vectors and the
   translations, smooth and without overshoot per component. Both are exact
   at the samples. Outside the recording the end poses are held.
3. With ``zero_at_start`` the pose at the first played time ``t_ref`` becomes
   the reference: ``T_rel(t) = T'(t) T'(t_ref)^-1`` (that is
   ``R_rel = R(t) R(t_ref)^T``, ``d_rel = d(t) - R_rel d(t_ref)``); without
   it the file's poses are kept, ``T(t) = T'(t) T_0``.
4. ``scale`` scales the rotation angle (about the same axis) and the
   translation: ``R_s = exp(s log R)``, ``d_s = s d``; 1 leaves the pose as is.

Scenario time ``t`` plays recording time ``t_first + time_offset_s + t``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from mrisim.motion.formats.recording import Recording, relative_to

__all__ = ["RecordedTrajectory"]


@dataclass(frozen=True)
class RecordedTrajectory:
    """A recording replayed in scenario time (see the module docstring)."""

    recording: Recording
    interpolation: str = "linear"
    time_offset_s: float = 0.0
    zero_at_start: bool = True
    scale: float = 1.0
    _rel: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        rec = self.recording
        rel_rot, rel_d = relative_to(
            rec.rotations, rec.translations_mm, rec.rotations[0], rec.translations_mm[0]
        )
        rotvec = Rotation.from_matrix(rel_rot).as_rotvec()
        object.__setattr__(self, "_rel", (rel_rot, rel_d, rotvec))

    @property
    def start_s(self) -> float:
        """Recording time played at scenario time 0."""
        return float(self.recording.t_s[0]) + self.time_offset_s

    def _relative(self, tau: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """``T'(tau)`` = pose relative to the first sample at recording times ``tau``."""
        rel_rot, rel_d, rotvec = self._rel
        t = self.recording.t_s
        tau = np.clip(tau, t[0], t[-1])
        if self.interpolation == "pchip":
            from scipy.interpolate import PchipInterpolator  # slow to import

            rv = PchipInterpolator(t, rotvec, axis=0)(tau)
            d = PchipInterpolator(t, rel_d, axis=0)(tau)
            return Rotation.from_rotvec(rv).as_matrix().reshape(-1, 3, 3), d
        rot = Slerp(t, Rotation.from_matrix(rel_rot))(tau).as_matrix().reshape(-1, 3, 3)
        d = np.stack([np.interp(tau, t, rel_d[:, j]) for j in range(3)], axis=1)
        return rot, d

    def __call__(self, t_s: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """Rotations (n, 3, 3) and translations (n, 3) mm at scenario times ``t_s``."""
        tau = self.start_s + np.asarray(t_s, dtype=np.float64).reshape(-1)
        rot, d = self._relative(tau)
        if self.zero_at_start:
            r0, d0 = self._relative(np.array([self.start_s]))
            rot, d = relative_to(rot, d, r0[0], d0[0])
        else:
            rec = self.recording
            rot0, d00 = rec.rotations[0], rec.translations_mm[0]
            rot, d = rot @ rot0, rot @ d00 + d
        if self.scale != 1.0:
            rv = Rotation.from_matrix(rot).as_rotvec() * self.scale
            rot, d = Rotation.from_rotvec(rv).as_matrix().reshape(-1, 3, 3), d * self.scale
        return rot, d
