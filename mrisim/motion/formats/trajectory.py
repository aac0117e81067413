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

A recording may hold hours at a kilohertz while a scan plays seconds of it:
only the **window** of samples that the asked times need is converted and
interpolated (the interpolator built once per window, every time of a call
evaluated at once). The window grows when a later call asks for times
outside it; since both interpolations are local (PCHIP's slopes use two
neighbours on each side, and the window keeps more), the poses are exactly
those of an interpolation over the whole recording.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from mrisim.motion.formats.recording import Recording, as_rotations, relative_to

__all__ = ["RecordedTrajectory"]

#: Recording time (s) a window reaches beyond the times asked, on each side.
WINDOW_PAD_S = 1.0
#: Samples a window keeps beyond those bracketing the times asked (PCHIP needs two).
WINDOW_PAD_SAMPLES = 4


@dataclass(frozen=True)
class _Window:
    """Samples ``lo:hi`` of a recording relative to its first sample, and their interpolator."""

    lo: int
    hi: int
    t_s: NDArray[np.float64]
    evaluate: object

    def covers(self, lo: int, hi: int) -> bool:
        return self.lo <= lo and hi <= self.hi


def _window(recording: Recording, lo: int, hi: int, interpolation: str) -> _Window:
    """The interpolator of ``T'`` over the samples ``lo:hi`` (see the module docstring)."""
    t = recording.t_s[lo:hi]
    rot, d = recording.poses(slice(lo, hi))
    rot0, d0 = recording.poses(slice(0, 1))
    rel_rot, rel_d = relative_to(rot, d, rot0[0], d0[0])
    if interpolation == "pchip":
        from scipy.interpolate import PchipInterpolator  # slow to import

        rv = PchipInterpolator(t, as_rotations(rel_rot).as_rotvec(), axis=0)
        dv = PchipInterpolator(t, rel_d, axis=0)

        def pchip(tau: NDArray) -> tuple[NDArray, NDArray]:
            return Rotation.from_rotvec(rv(tau)).as_matrix().reshape(-1, 3, 3), dv(tau)

        return _Window(lo, hi, t, pchip)
    slerp = Slerp(t, as_rotations(rel_rot))

    def linear(tau: NDArray) -> tuple[NDArray, NDArray]:
        rot = slerp(tau).as_matrix().reshape(-1, 3, 3)
        d = np.stack([np.interp(tau, t, rel_d[:, j]) for j in range(3)], axis=1)
        return rot, d

    return _Window(lo, hi, t, linear)


@dataclass(frozen=True)
class RecordedTrajectory:
    """A recording replayed in scenario time (see the module docstring)."""

    recording: Recording
    interpolation: str = "linear"
    time_offset_s: float = 0.0
    zero_at_start: bool = True
    scale: float = 1.0
    _cache: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    @property
    def start_s(self) -> float:
        """Recording time played at scenario time 0."""
        return float(self.recording.t_s[0]) + self.time_offset_s

    @property
    def end_s(self) -> float:
        """Scenario time of the recording's last sample (later, its last pose is held)."""
        return float(self.recording.t_s[-1]) - self.start_s

    def _window_for(self, tau: NDArray[np.float64]) -> _Window:
        """A window holding every sample the interpolation at ``tau`` uses."""
        t = self.recording.t_s
        lo_t, hi_t = float(tau.min()), float(tau.max())
        lo = int(np.searchsorted(t, lo_t, side="right")) - 1
        hi = int(np.searchsorted(t, hi_t, side="left")) + 1
        lo, hi = max(lo - WINDOW_PAD_SAMPLES, 0), min(hi + WINDOW_PAD_SAMPLES, t.size)
        win = self._cache.get("window")
        if win is not None and win.covers(lo, hi):
            return win
        if win is not None:
            lo_t, hi_t = min(lo_t, float(t[win.lo])), max(hi_t, float(t[win.hi - 1]))
        lo = int(np.searchsorted(t, lo_t - WINDOW_PAD_S, side="right")) - 1
        hi = int(np.searchsorted(t, hi_t + WINDOW_PAD_S, side="left")) + 1
        lo, hi = max(lo - WINDOW_PAD_SAMPLES, 0), min(hi + WINDOW_PAD_SAMPLES, t.size)
        win = _window(self.recording, lo, hi, self.interpolation)
        self._cache["window"] = win
        return win

    def _relative(self, tau: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """``T'(tau)`` = pose relative to the first sample at recording times ``tau``."""
        t = self.recording.t_s
        tau = np.clip(tau, t[0], t[-1])
        if tau.size == 0:
            return np.zeros((0, 3, 3)), np.zeros((0, 3))
        return self._window_for(tau).evaluate(tau)

    def _reference(self) -> tuple[NDArray, NDArray]:
        """``T'(t_ref)``, the pose played at scenario time 0 (computed once)."""
        if "reference" not in self._cache:
            r0, d0 = self._relative(np.array([self.start_s]))
            self._cache["reference"] = (r0[0], d0[0])
        return self._cache["reference"]

    def _first(self) -> tuple[NDArray, NDArray]:
        """The recording's first pose ``T_0`` (converted once)."""
        if "first" not in self._cache:
            rot0, d0 = self.recording.poses(slice(0, 1))
            self._cache["first"] = (rot0[0], d0[0])
        return self._cache["first"]

    def __call__(self, t_s: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """Rotations (n, 3, 3) and translations (n, 3) mm at scenario times ``t_s``."""
        tau = self.start_s + np.asarray(t_s, dtype=np.float64).reshape(-1)
        rot, d = self._relative(tau)
        if self.zero_at_start:
            r0, d0 = self._reference()
            rot, d = relative_to(rot, d, r0, d0)
        else:
            rot0, d00 = self._first()
            rot, d = rot @ rot0, rot @ d00 + d
        if self.scale != 1.0:
            rv = as_rotations(rot).as_rotvec() * self.scale
            rot, d = Rotation.from_rotvec(rv).as_matrix().reshape(-1, 3, 3), d * self.scale
        return rot, d
