"""The two reference estimators: the oracle (truth) and none (no correction)."""

from __future__ import annotations

import numpy as np

from mrisim.estimators.base import register
from mrisim.pose import Pose
from mrisim.tracking import MotionTrajectory, TrackerSample, TrackerSetup

__all__ = ["OracleEstimator", "NoCorrection"]


@register("oracle")
class OracleEstimator:
    """The true pose at the spoke's time: its acquisition is the gold standard.

    Parameters
    ----------
    truth : MotionTrajectory
        Ground truth, handed over explicitly by the simulator when it builds
        the oracle (``needs_truth``); nothing in the loop passes it.
    """

    name = "oracle"
    needs_truth = True

    def __init__(self, *, truth: MotionTrajectory) -> None:
        self._truth = truth

    def reset(self, setup: TrackerSetup) -> None:
        """Nothing to forget."""

    def update(self, sample: TrackerSample) -> None:
        """Samples are ignored."""

    def predict(self, t_s: float) -> Pose:
        """The true pose at ``t_s``."""
        rot, d = self._truth.rotations_translations(np.array([t_s], dtype=np.float64))
        return Pose(rot[0], d[0])


@register("none")
class NoCorrection:
    """No prospective correction: the FOV stays at the reference pose."""

    name = "none"

    def reset(self, setup: TrackerSetup) -> None:
        """Nothing to forget."""

    def update(self, sample: TrackerSample) -> None:
        """Samples are ignored."""

    def predict(self, t_s: float) -> Pose:
        """The reference pose."""
        return Pose.identity()
