"""One estimator's side of the prospective-correction loop.

For each spoke, in acquisition order, the loop hands the estimator every
tracker sample that has arrived by the spoke's time (:mod:`mrisim.estimators.feed`), asks
it for the pose it expects then, and the scanner updates the FOV with that
pose and records the spoke (:meth:`mrisim.scanner.scanner.Scanner.record`).
:class:`ProspectiveScan` is the estimator's state in that loop (its feed and
how many spokes it has seen); :class:`AcquisitionResult` what a recording
gives; :class:`EstimatorFailed` an estimator's failure, which costs only itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mrisim.estimators.contract import Estimator, check_pose
from mrisim.estimators.feed import SampleFeed
from mrisim.geometry.pose import Pose
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["AcquisitionResult", "EstimatorFailed", "ProspectiveScan", "STAGES"]


#: Where an estimator's own code runs, in the order a run calls it.
STAGES = ("construction", "reset", "update", "predict", "smooth")


class EstimatorFailed(RuntimeError):
    """An estimator raised, or returned an invalid pose, during the acquisition.

    Attributes
    ----------
    label : str
        The estimator's name in the results.
    spoke : int or None
        The spoke at which it failed (None: outside the spoke loop).
    stage : str
        The call that failed, one of :data:`STAGES`: ``construction`` (its
        ``__init__``), ``reset``, ``update``, ``predict`` (an invalid pose
        counts as ``predict``'s) or ``smooth`` (the hybrid pass).
    message : str
        One line: ``estimator 'NAME' failed at spoke S in update: ValueError: ...``.
    """

    def __init__(self, label: str, spoke: int | None, cause: BaseException, *, stage: str) -> None:
        if stage not in STAGES:
            raise ValueError(f"stage {stage!r}; allowed: {', '.join(STAGES)}")
        where = f"in {stage}" if spoke is None else f"at spoke {spoke} in {stage}"
        detail = str(cause).splitlines()[0] if str(cause) else ""
        self.label, self.spoke, self.stage = label, spoke, stage
        self.message = f"estimator {label!r} failed {where}: {type(cause).__name__}: {detail}"
        super().__init__(self.message)


@dataclass(frozen=True)
class AcquisitionResult:
    """One estimator's acquisition.

    Attributes
    ----------
    label : str
        The estimator's name in the results.
    kspace : ndarray, shape (n_spokes, n_readout), complex
        Recorded spokes at their nominal coordinates; (n_coils, n_spokes,
        n_readout) with a coil array.
    rotation_hat : ndarray, shape (n_spokes, 3, 3)
        Pose the FOV was updated with, per spoke.
    translation_hat_mm : ndarray, shape (n_spokes, 3)
        Translation the FOV was updated with, per spoke (mm).
    step_ms : ndarray, shape (n_spokes,)
        Wall time of the estimator's ``update`` calls and its ``predict`` for
        that spoke (ms).
    """

    label: str
    kspace: NDArray[np.complex128]
    rotation_hat: NDArray[np.float64]
    translation_hat_mm: NDArray[np.float64]
    step_ms: NDArray[np.float64]


class ProspectiveScan:
    """A scan in progress: one estimator, fed by the feeding rule, spokes in time order.

    :meth:`mrisim.scanner.scanner.Scanner.record` records spokes with it; a
    scan that goes on after its last spoke (spokes reacquired at the end,
    :mod:`mrisim.run.hybrid`) is recorded again with later times, and the
    estimator carries on from where it was.

    Parameters
    ----------
    estimator : Estimator
        Reset here with ``setup``.
    setup : TrackerSetup
        Reference geometry, noise and timing.
    samples : sequence of TrackerSample
        All tracker samples, in time order; each reaches the estimator once it
        has arrived.
    label : str
        Name for the results and the progress bar.
    progress : bool
        Show a progress bar.

    Raises
    ------
    EstimatorFailed
        The estimator's ``reset`` raised.
    """

    def __init__(
        self,
        estimator: Estimator,
        setup: TrackerSetup,
        samples: Sequence[TrackerSample],
        *,
        label: str,
        progress: bool = False,
    ) -> None:
        self.label = label
        self.progress = progress
        try:
            self._feed = SampleFeed(estimator, setup, samples)
        except Exception as exc:  # the estimator's own code: it costs only this estimator
            raise EstimatorFailed(label, None, exc, stage="reset") from exc
        self.n_recorded = 0

    def next_pose(self, t_s: float) -> tuple[Pose, float]:
        """The estimator's pose for the next spoke, at ``t_s``, and the wall time it took (ms).

        Counts the spoke as recorded.

        Raises
        ------
        EstimatorFailed
            The estimator raised or returned an invalid pose; the message names
            it, the spoke (counted from the scan's first) and the call.
        """
        spoke = self.n_recorded
        try:
            pose_hat, step_ms = self._feed.step(t_s)
            check_pose(pose_hat, self.label, spoke)
        except Exception as exc:  # the estimator's own code: it costs only this estimator
            raise EstimatorFailed(self.label, spoke, exc, stage=self._feed.stage) from exc
        self.n_recorded += 1
        return pose_hat, step_ms
