"""The estimator plug-in contract: one tracker sample in, one pose out.

An estimator is a filterpy-like object: ``reset(setup)`` once, then for each
spoke ``update(sample)`` for every tracker sample that has arrived, then
``predict(t_s)`` for the pose expected at the spoke's time.
:func:`mrisim.estimators.check.check_estimator` (``from mrisim.estimators
import check_estimator``) checks an implementation against the rules below.

Rules
-----
- ``reset`` forgets everything; the same inputs after a reset give the same
  outputs.
- ``update`` takes samples in time order. A NaN entry of ``sample.y`` is a
  missing measurement, and a sample may be missing entirely (all NaN). The
  arrays of the sample and of the set-up are read-only and shared with the
  other estimators of the run.
- ``predict`` returns a finite pose with ``R`` in SO(3), never NaN, and does
  not change the estimator's state: asking twice gives the same pose, and
  asking does not change what later updates give.

Optional: ``smooth(setup, samples, times_s)``, the non-causal estimate after
the scan, used by the retrospective (hybrid) correction
(:mod:`mrisim.run.hybrid`). It is given every tracker sample (past and
future of each time) and returns one pose per time. It works from its
arguments and the estimator's parameters alone: it must not change the
estimator's state (a ``predict`` or ``update`` after it gives what it would
have given without it), and it follows the rules of ``predict`` for what it
returns. An estimator without it gets the generic default,
:func:`mrisim.estimators.smoothing.smooth_static_fits` (a local quadratic fit
of the per-sample static fits). The built-ins: the Kalman filters run their
Rauch-Tung-Striebel smoother, the Hankel estimator solves its window problem
on centred windows, the oracle returns the truth.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import is_rotation
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["Estimator", "CONTRACT_METHODS", "OPTIONAL_METHODS", "InvalidPoseError", "check_pose"]

#: The methods every estimator has.
CONTRACT_METHODS = ("reset", "update", "predict")

#: The methods an estimator may have.
OPTIONAL_METHODS = ("smooth",)


@runtime_checkable
class Estimator(Protocol):
    """One sample in, one pose out.

    Attributes
    ----------
    name : str
        Short name, used in results.
    needs_truth : bool, optional
        If a class sets it to True (only the oracle should), the simulator
        passes the ground-truth motion to its constructor as ``truth=``.
    """

    name: str

    def reset(self, setup: TrackerSetup) -> None:
        """Forget everything; take the reference geometry, noise and timing."""
        ...

    def update(self, sample: TrackerSample) -> None:
        """Take one arrived sample (NaN entries are missing data)."""
        ...

    def predict(self, t_s: float) -> Pose:
        """Pose expected at time ``t_s``; ``R`` in SO(3), never NaN."""
        ...

    # Optional (not part of the runtime-checked protocol):
    #
    # def smooth(self, setup: TrackerSetup, samples: Sequence[TrackerSample],
    #            times_s: ArrayLike) -> list[Pose]:
    #     """Poses at ``times_s`` from every sample, past and future; no state change."""


#: Largest translation component (mm) a pose may have: ten times a scanner bore's length.
MAX_TRANSLATION_MM = 1e4


class InvalidPoseError(ValueError):
    """An estimator returned something that is not a finite rigid pose."""


def check_pose(pose: object, label: str, spoke: int) -> Pose:
    """``pose`` if it is a finite rigid pose; otherwise :class:`InvalidPoseError` saying why.

    The message names the estimator, the spoke and the part at fault (not a
    Pose, a translation that is not finite or beyond :data:`MAX_TRANSLATION_MM`, a rotation that
    is not in SO(3)).
    """
    where = f"estimator {label!r} returned an invalid pose at spoke {spoke}"
    if not isinstance(pose, Pose):
        raise InvalidPoseError(f"{where}: a {type(pose).__name__}, not a mrisim.geometry.pose.Pose")
    if not np.all(np.isfinite(pose.translation_mm)):
        raise InvalidPoseError(f"{where}: the translation is not finite ({pose.translation_mm})")
    if np.max(np.abs(pose.translation_mm)) > MAX_TRANSLATION_MM:
        raise InvalidPoseError(
            f"{where}: the translation {pose.translation_mm} mm is beyond "
            f"{MAX_TRANSLATION_MM:g} mm, which no head in a scanner reaches"
        )
    if not is_rotation(pose.rotation):
        raise InvalidPoseError(
            f"{where}: the rotation is not in SO(3) ({_rotation_fault(pose.rotation)})"
        )
    return pose


def _rotation_fault(rotation: np.ndarray) -> str:
    """What keeps a 3x3 matrix out of SO(3), with the numbers shown to the digit that fails.

    ``det 1.0010, |R^T R - I| 1.0e-03``: the determinant with four decimals
    (more where four round it to 1), and the largest entry of ``R^T R - I``.
    """
    r = np.asarray(rotation, dtype=np.float64)
    if not np.all(np.isfinite(r)):
        return "not finite"
    det = float(np.linalg.det(r))
    decimals = 4
    while decimals < 12 and f"{det:.{decimals}f}" == f"{1.0:.{decimals}f}":
        decimals += 1
    orthogonality = float(np.max(np.abs(r.T @ r - np.eye(3))))
    return f"det {det:.{decimals}f}, |R^T R - I| {orthogonality:.1e}"
