"""The two reference estimators: the oracle (the truth) and none (no correction)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from mrisim.estimators.params import EstimatorParams
from mrisim.geometry.pose import Pose, RigidMotion
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["OracleEstimator", "NoCorrection", "NoParams"]


class NoParams(EstimatorParams):
    """An estimator without parameters."""


class OracleEstimator:
    """The true pose at the spoke's time: its acquisition is the gold standard.

    Parameters
    ----------
    truth : RigidMotion
        Ground truth, handed over explicitly by the simulator when it builds
        the oracle (``needs_truth``); nothing in the loop passes it.
    """

    name = "oracle"
    needs_truth = True
    Params = NoParams

    def __init__(self, params: NoParams | None = None, /, *, truth: RigidMotion) -> None:
        self.params = NoParams.build(params)
        self._truth = truth

    def reset(self, setup: TrackerSetup) -> None:
        """Nothing to forget."""

    def update(self, sample: TrackerSample) -> None:
        """Samples are ignored."""

    def predict(self, t_s: float) -> Pose:
        """The true pose at ``t_s``."""
        rot, d = self._truth.rotations_translations(np.array([t_s], dtype=np.float64))
        return Pose(rot[0], d[0])

    def smooth(
        self, setup: TrackerSetup, samples: Sequence[TrackerSample], times_s: ArrayLike
    ) -> list[Pose]:
        """The true poses at ``times_s``: after the scan the oracle still knows the truth."""
        times = np.asarray(times_s, dtype=np.float64).reshape(-1)
        rot, d = self._truth.rotations_translations(times)
        return [Pose(r, t) for r, t in zip(rot, d, strict=True)]


class NoCorrection:
    """No prospective correction: the FOV stays at the reference pose."""

    name = "none"
    Params = NoParams

    def __init__(self, params: NoParams | None = None, /) -> None:
        self.params = NoParams.build(params)

    def reset(self, setup: TrackerSetup) -> None:
        """Nothing to forget."""

    def update(self, sample: TrackerSample) -> None:
        """Samples are ignored."""

    def predict(self, t_s: float) -> Pose:
        """The reference pose."""
        return Pose.identity()
