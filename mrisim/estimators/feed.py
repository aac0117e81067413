"""The one feeding rule: an estimator gets exactly what has arrived, once each, in order.

Used by the acquisition loop (one prediction per spoke), the tracking studies
(one per sample time) and :mod:`mrisim.estimators.check`. Before ``predict(t)`` the
estimator gets every sample whose ``arrival_s <= t`` (with 1e-9 s of
tolerance for times computed in floating point), each once and in time order.
Nothing else reaches it: not the truth, not later samples.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.estimators.contract import Estimator
from mrisim.geometry.pose import Pose
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["ARRIVAL_TOL_S", "SampleFeed", "track"]

#: Arrival times are compared with prediction times computed in floating point.
ARRIVAL_TOL_S = 1e-9


class SampleFeed:
    """Feeds an estimator the way the scanner does: only what has arrived.

    Parameters
    ----------
    estimator : Estimator
        Reset here with ``setup``.
    setup : TrackerSetup
        Reference geometry, noise and timing.
    samples : sequence of TrackerSample
        All tracker samples, in time order.

    Notes
    -----
    :meth:`step` must be called with non-decreasing times.
    """

    def __init__(
        self, estimator: Estimator, setup: TrackerSetup, samples: Sequence[TrackerSample]
    ) -> None:
        self.estimator = estimator
        self._samples = samples
        self._arrivals = np.array([s.arrival_s for s in samples])
        self._next = 0
        #: The contract call in progress, or the last one made: ``reset``,
        #: ``update`` or ``predict`` (what a failure names).
        self.stage = "reset"
        estimator.reset(setup)

    @property
    def delivered(self) -> int:
        """Number of samples handed over so far."""
        return self._next

    def step(self, t_s: float) -> tuple[Pose, float]:
        """Deliver what has arrived by ``t_s``, then predict.

        Returns
        -------
        pose : Pose
            The estimator's prediction for ``t_s``.
        step_ms : float
            Wall time of the ``update`` calls and the ``predict`` (ms).
        """
        start = time.perf_counter()
        n = len(self._samples)
        self.stage = "update"
        while self._next < n and self._arrivals[self._next] <= t_s + ARRIVAL_TOL_S:
            self.estimator.update(self._samples[self._next])
            self._next += 1
        self.stage = "predict"
        pose = self.estimator.predict(t_s)
        return pose, (time.perf_counter() - start) * 1e3


def track(
    estimator: Estimator,
    setup: TrackerSetup,
    samples: Sequence[TrackerSample],
    times_s: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Feed an estimator with the feeding rule and predict at each time.

    Parameters
    ----------
    estimator : Estimator
        Reset here with ``setup``.
    setup : TrackerSetup
        Reference geometry, noise and timing.
    samples : sequence of TrackerSample
        All samples, in time order.
    times_s : array_like, shape (n,)
        Non-decreasing prediction times (s).

    Returns
    -------
    rotations : ndarray, shape (n, 3, 3)
        Predicted rotations.
    translations_mm : ndarray, shape (n, 3)
        Predicted translations (mm).
    step_ms : ndarray, shape (n,)
        Wall time of the ``update`` calls and the ``predict`` of each time (ms).
    """
    times = np.asarray(times_s, dtype=np.float64).reshape(-1)
    n = times.size
    rotations = np.empty((n, 3, 3))
    translations = np.empty((n, 3))
    step_ms = np.empty(n)
    feed = SampleFeed(estimator, setup, samples)
    for k, t in enumerate(times):
        pose, step_ms[k] = feed.step(float(t))
        rotations[k] = pose.rotation
        translations[k] = pose.translation_mm
    return rotations, translations, step_ms
