"""A tracking study's traces: truth, tracker samples and segmentation, and their subsampling.

Every trace is simulated with its own generator, spawned from the study's
seed in the order of the file (:func:`simulate_traces`), so a trace's samples
do not depend on the other traces or on how the tracking is run. The
simulation itself is the one tracking-only simulation,
:func:`mrisim.experiments.traces.track_motion`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from mrisim.experiments.study.criteria import (
    Segmentation,
    noise_free_poses,
    segment_motion,
    segmentation_from_masks,
)
from mrisim.experiments.study.spec import StudySpec, StudyTrace
from mrisim.experiments.traces import track_motion
from mrisim.motion.model import Motion
from mrisim.tracker.model import TrackerConfig
from mrisim.tracker.samples import TrackerSetup

__all__ = ["SimulatedTrace", "simulate_trace", "simulate_traces", "subsample_trace"]


@dataclass(frozen=True)
class SimulatedTrace:
    """A trace's truth, tracker samples and segmentation, at its scored times.

    Attributes
    ----------
    spec : StudyTrace
        The trace as the study file gives it.
    motion : Motion
        The true motion.
    config, setup : TrackerConfig, TrackerSetup
        The tracker, and the reference geometry and noise the estimators get.
    t_s : ndarray, shape (n,)
        Sample times (s).
    y : ndarray, shape (n, 3N + 3M)
        Measured samples.
    rot_true, d_true_mm : ndarray, shape (n, 3, 3) and (n, 3)
        The true pose at each time.
    rot_ref, d_ref_mm : ndarray, shape (n, 3, 3) and (n, 3)
        The pose a noise-free tracker would report (:func:`noise_free_poses`).
    seg : Segmentation
        Movements and motion-free time.
    """

    spec: StudyTrace
    motion: Motion
    config: TrackerConfig
    setup: TrackerSetup
    t_s: NDArray[np.float64]
    y: NDArray[np.float64]
    rot_true: NDArray[np.float64]
    d_true_mm: NDArray[np.float64]
    rot_ref: NDArray[np.float64]
    d_ref_mm: NDArray[np.float64]
    seg: Segmentation

    @property
    def name(self) -> str:
        """The trace's name in the results."""
        return self.spec.name


def simulate_trace(spec: StudySpec, index: int, rng: np.random.Generator) -> SimulatedTrace:
    """Simulate ``spec.traces[index]``: its motion, the tracker's samples, its segmentation."""
    trace = spec.traces[index]
    where = f"{spec.source}: traces[{index}].motion"
    config = spec.tracker_config()
    tracked = track_motion(
        trace.motion,
        config=config,
        duration_s=spec.duration_s,
        rng=rng,
        base_dir=spec.base_dir,
        where=where,
    )
    motion, setup, t_s, y = tracked.motion, tracked.setup, tracked.t_s, tracked.y
    rot, d = motion.rotations_translations(t_s)
    rot_ref, d_ref = noise_free_poses(rot, d, config, setup)
    seg = segment_motion(t_s, rot, d, spec.criteria)
    return SimulatedTrace(trace, motion, config, setup, t_s, y, rot, d, rot_ref, d_ref, seg)


def simulate_traces(spec: StudySpec) -> list[SimulatedTrace]:
    """Every trace of the study, each from its own generator spawned from ``spec.seed``."""
    seeds = np.random.SeedSequence(spec.seed).spawn(len(spec.traces))
    return [simulate_trace(spec, i, np.random.default_rng(s)) for i, s in enumerate(seeds)]


def subsample_trace(data: SimulatedTrace, every: int) -> SimulatedTrace:
    """Every ``every``-th sample of a trace, with its segmentation sliced alike.

    The masks (moving, MFT) are those of the full trace, taken at the kept
    samples, so a sample is in the MFT of the subsampled trace exactly when it
    is in the full one's.
    """
    if every == 1:
        return data
    sl = slice(None, None, every)
    seg = segmentation_from_masks(data.seg.moving[sl], data.seg.mft[sl])
    return replace(
        data,
        t_s=data.t_s[sl],
        y=data.y[sl],
        rot_true=data.rot_true[sl],
        d_true_mm=data.d_true_mm[sl],
        rot_ref=data.rot_ref[sl],
        d_ref_mm=data.d_ref_mm[sl],
        seg=seg,
    )
