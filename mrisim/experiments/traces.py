"""Tracking-only traces: a true motion and what a tracker measured of it.

:func:`track_motion` is the one tracking-only simulation (a motion and its
tracker samples) of the tracking and latency studies;
:func:`tracker_samples` turns its arrays into the samples an estimator is fed.
The tracking study's traces (their segmentation and subsampling) are in
:mod:`mrisim.experiments.study.traces`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mrisim.motion.model import Motion, MotionComponent, build_motion, check_reach
from mrisim.tracker.model import TrackerConfig, simulate_tracking
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["TrackedMotion", "track_motion", "tracker_samples"]


@dataclass(frozen=True)
class TrackedMotion:
    """A motion and what a tracker measured of it: the one tracking-only simulation.

    Attributes
    ----------
    motion : Motion
        The true motion.
    setup : TrackerSetup
        The reference geometry and noise the estimators get.
    t_s : ndarray, shape (n,)
        Sample times (s).
    y : ndarray, shape (n, 3N + 3M)
        Measured samples.
    """

    motion: Motion
    setup: TrackerSetup
    t_s: NDArray[np.float64]
    y: NDArray[np.float64]


def track_motion(
    components: Sequence[MotionComponent],
    *,
    config: TrackerConfig,
    duration_s: float,
    rng: np.random.Generator,
    base_dir: Path | None,
    where: str,
) -> TrackedMotion:
    """Simulate one tracking-only trace: build the motion, check its reach, track it.

    The motion and then the tracker's noise are drawn from ``rng``, in that
    order (studies and latency studies alike).

    Parameters
    ----------
    components : sequence of MotionComponent
        The trace's motion, as a file gives it.
    config : TrackerConfig
        The tracker.
    duration_s : float
        Length of the trace (s).
    rng : numpy.random.Generator
        The trace's own generator.
    base_dir : Path, optional
        Folder a replayed file is relative to.
    where : str
        The trace's place in its file, for messages.
    """
    motion = build_motion(
        list(components), duration_s=duration_s, rng=rng, base_dir=base_dir, where=where
    )
    check_reach(motion, duration_s, where=where)
    setup, samples = simulate_tracking(motion, config, duration_s, rng)
    t_s = np.array([s.t_s for s in samples])
    y = np.array([s.y for s in samples])
    return TrackedMotion(motion, setup, t_s, y)


def tracker_samples(
    t_s: Sequence[float] | NDArray, y: NDArray, latency_s: float
) -> list[TrackerSample]:
    """The tracker samples of a trace: measured at ``t_s``, delivered ``latency_s`` later."""
    return [
        TrackerSample(t_s=float(t), arrival_s=float(t + latency_s), y=y[i])
        for i, t in enumerate(t_s)
    ]
