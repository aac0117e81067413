"""Ground-truth 6-DOF head motion: the trajectory built from a list of components.

:func:`build_motion` turns validated components (:mod:`mrisim.motion.components`)
into a :class:`Motion`, the ground truth of a run.

Composition is **additive in the parameters**: the six parameters of all
components are summed, then ``R = Rotation.from_euler("xyz", [rx, ry, rz],
degrees=True)`` (extrinsic x, then y, then z: ``R = Rz Ry Rx``, as
:meth:`mrisim.geometry.pose.Pose.from_euler_deg`) and ``d = [tx, ty, tz]``. This is
exact for motion about a single axis and first order in the angles otherwise
(rotations do not commute). A ``replay`` is different: a recording is a
sequence of rigid transforms, replayed exactly (rotations composed) and
composed on top of the summed parametric motion
(:meth:`Motion.rotations_translations`). An empty list means no motion.
:func:`check_reach` refuses a motion that leaves the bore.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from mrisim.errors import MrisimInputError
from mrisim.geometry.pose import Pose, RigidMotion
from mrisim.motion.components import MotionComponent, Params, as_times
from mrisim.motion.formats.trajectory import RecordedTrajectory

__all__ = ["Motion", "build_motion", "check_reach", "replay_gaps", "MAX_REACH_MM"]


class Motion:
    """Ground-truth rigid motion: summed parametric components, replays composed on top.

    Implements :class:`RigidMotion`. Build it with
    :func:`build_motion`.

    Attributes
    ----------
    components : tuple
        The validated components, in order.
    duration_s : float
        The run's duration the components were built for.
    """

    def __init__(self, components: Sequence, evaluators: Sequence, duration_s: float) -> None:
        self.components = tuple(components)
        self._evaluators = tuple(evaluators)
        self.duration_s = float(duration_s)

    def parameters(self, t_s: ArrayLike) -> Params:
        """The motion as six parameters at times ``t_s``.

        Without ``replay`` components these are the summed parameters of the
        components. With one, they are the Euler parameters of the composed
        pose of :meth:`rotations_translations` (``as_euler("xyz")``).

        Parameters
        ----------
        t_s : array_like, shape (n,) or scalar
            Times (s).

        Returns
        -------
        ndarray, shape (n, 6)
            ``[tx, ty, tz]`` in mm and ``[rx, ry, rz]`` in degrees (extrinsic
            x-y-z Euler angles).
        """
        t = as_times(t_s)
        if not self._rigid:
            return self._summed(t)
        rot, d = self.rotations_translations(t)
        return np.column_stack([d, Rotation.from_matrix(rot).as_euler("xyz", degrees=True)])

    def _summed(self, t: NDArray[np.float64]) -> Params:
        total = np.zeros((t.size, 6))
        for evaluate in self._evaluators:
            if not isinstance(evaluate, RecordedTrajectory):
                total += evaluate(t)
        return total

    @property
    def _rigid(self) -> list[RecordedTrajectory]:
        return [e for e in self._evaluators if isinstance(e, RecordedTrajectory)]

    def rotations_translations(
        self, t_s: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Rotations ``(n, 3, 3)`` and translations ``(n, 3)`` (mm) at times ``t_s``.

        The parametric components' summed parameters give ``(R_p, d_p)``;
        each ``replay`` component, in list order, is then composed on top:
        ``R = R_replay R_p``, ``d = R_replay d_p + d_replay``. A single replay
        alone is thus exactly its recording.
        """
        t = as_times(t_s)
        p = self._summed(t)
        rot = Rotation.from_euler("xyz", p[:, 3:], degrees=True).as_matrix().reshape(-1, 3, 3)
        d = p[:, :3].copy()
        for replay in self._rigid:
            r_rep, d_rep = replay(t)
            rot = r_rep @ rot
            d = np.einsum("nij,nj->ni", r_rep, d) + d_rep
        return rot, d

    def pose_at(self, t_s: float) -> Pose:
        """The pose at one time."""
        rot, d = self.rotations_translations(np.array([float(t_s)]))
        return Pose(rot[0], d[0])


#: Farthest the head may move from its reference pose (mm): beyond it, it has left the bore.
MAX_REACH_MM = 1000.0


def check_reach(motion: RigidMotion, duration_s: float, *, where: str) -> None:
    """Refuse motion that is not finite or leaves :data:`MAX_REACH_MM` of the reference pose.

    Checked on 2001 times over ``[0, duration_s]``.

    Raises
    ------
    MrisimInputError
        Naming ``where``, the time and the distance.
    """
    times = np.linspace(0.0, max(float(duration_s), 0.0), 2001)
    rot, d = motion.rotations_translations(times)
    finite = np.isfinite(d).all(axis=1) & np.isfinite(rot).all(axis=(1, 2))
    if not finite.all():
        k = int(np.argmin(finite))
        raise MrisimInputError(
            f"{where}: the pose is not finite at t = {times[k]:.3g} s; "
            "the components' amplitudes and rates must stay finite when summed"
        )
    largest = np.abs(d).max(axis=1, keepdims=True)
    reach = largest[:, 0] * np.linalg.norm(d / np.maximum(largest, 1.0), axis=1)  # no overflow
    if reach.max() > MAX_REACH_MM:
        k = int(np.argmax(reach))
        raise MrisimInputError(
            f"{where}: the head would move {reach[k]:.3g} mm from its reference pose "
            f"(at t = {times[k]:.3g} s); allowed: at most {MAX_REACH_MM:g} mm"
        )


def replay_gaps(motion: Motion, duration_s: float, *, where: str) -> list[str]:
    """One line for each replay whose recording ends before the scan does.

    Past its last sample a replay holds the last pose, so a ``time_offset_s``
    beyond the recording's end replays a motion-free scan; the line says so.
    """
    lines = []
    for i, (comp, ev) in enumerate(zip(motion.components, motion._evaluators, strict=True)):
        if isinstance(ev, RecordedTrajectory) and ev.end_s < duration_s:
            rec = ev.recording
            if ev.end_s <= 0:
                what = "the whole scan lies past its end: the replay is motion-free"
            else:
                what = f"only the first {ev.end_s:.3g} s of the scan move, then the last pose holds"
            lines.append(
                f"{where}[{i}]: '{rec.path}' ends at {float(rec.t_s[-1]):.6g} s, the scan plays "
                f"its {ev.start_s:.6g}-{ev.start_s + duration_s:.6g} s; {what} "
                f"(time_offset_s: {comp.time_offset_s:g})"
            )
    return lines


def build_motion(
    components: Sequence[MotionComponent],
    *,
    duration_s: float,
    rng: np.random.Generator,
    base_dir: Path | None = None,
    where: str = "motion",
) -> Motion:
    """Build the ground-truth trajectory from validated components.

    Parameters
    ----------
    components : sequence of MotionComponent
        Validated component models (an empty sequence means no motion).
    duration_s : float
        Run duration (s); random components are generated over ``[0,
        duration_s]``.
    rng : numpy.random.Generator
        Source of the random components, drawn in list order.
    base_dir : Path, optional
        Directory that relative ``replay`` files are resolved against (the
        scenario file's directory); the working directory if None.
    where : str
        Location prefix for error messages, e.g. ``"motion"`` gives
        ``"motion[2].file: ..."``.

    Raises
    ------
    MrisimInputError
        A bad duration, a missing or malformed trace file.
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise MrisimInputError(f"{where}: duration_s must be a finite number > 0, got {duration_s}")
    evaluators = [
        comp._evaluator(duration_s=duration_s, rng=rng, base_dir=base_dir, where=f"{where}[{i}]")
        for i, comp in enumerate(components)
    ]
    return Motion(components, evaluators, duration_s)
