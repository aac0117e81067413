"""Tracking-only parameter studies (the paper's Fig. 1): no imaging, just poses.

A study feeds long tracker traces to estimators over a grid of one parameter
each (the Hankel window ``w``, the UKF's ``nu``) and scores every variant with
the paper's two criteria over the motion-free time (MFT), plus what the paper
could not measure without a ground truth (the pose error during motion and
the convergence time after it). The stages, one module each:

- :mod:`~mrisim.experiments.study.spec`: the study file's models, its variants (a
  reference, or one value of a sweep), loading and validation;
- :mod:`~mrisim.experiments.study.traces`: a trace's truth, tracker samples and
  segmentation, subsampling;
- :mod:`~mrisim.experiments.study.criteria`: the MFT, the criteria, one run's row;
- :mod:`~mrisim.experiments.study.run`: :func:`run_study`, the tracking jobs through
  :func:`mrisim.parallel.parallel_map`, results keyed by ``(trace, label, value)``;
- :mod:`~mrisim.experiments.study.report`: ``criteria.csv``, ``criteria.json``,
  ``README_section.md`` and the text table;
- :mod:`~mrisim.experiments.study.figures`: ``tradeoff.png`` and ``tracking_TRACE_LABEL.png``.

:func:`run_study` writes them all into the output folder atomically.
"""

from mrisim.estimators.feed import track
from mrisim.experiments.study.criteria import (
    CriteriaRow,
    Segmentation,
    convergence_times,
    criteria_row,
    criterion1_mae,
    criterion2_std,
    noise_free_poses,
    predicted_observations,
    segment_motion,
    segmentation_from_masks,
)
from mrisim.experiments.study.figures import plot_window, tracking_figures, tradeoff_figure
from mrisim.experiments.study.report import CRITERIA_COLUMNS, format_criteria_table, study_summary
from mrisim.experiments.study.run import run_study, track_variant
from mrisim.experiments.study.spec import (
    CriteriaSpec,
    EstimatorSweep,
    EstimatorVariant,
    StudySpec,
    StudyTrace,
    load_study,
    parse_study,
    study_variants,
)
from mrisim.experiments.study.traces import (
    SimulatedTrace,
    simulate_trace,
    simulate_traces,
    subsample_trace,
)
from mrisim.experiments.traces import tracker_samples

__all__ = [
    "StudySpec",
    "StudyTrace",
    "EstimatorSweep",
    "CriteriaSpec",
    "EstimatorVariant",
    "Segmentation",
    "CriteriaRow",
    "SimulatedTrace",
    "CRITERIA_COLUMNS",
    "load_study",
    "parse_study",
    "study_variants",
    "simulate_trace",
    "simulate_traces",
    "subsample_trace",
    "tracker_samples",
    "track",
    "track_variant",
    "segment_motion",
    "segmentation_from_masks",
    "predicted_observations",
    "criterion1_mae",
    "criterion2_std",
    "noise_free_poses",
    "convergence_times",
    "criteria_row",
    "run_study",
    "study_summary",
    "format_criteria_table",
    "tradeoff_figure",
    "tracking_figures",
    "plot_window",
]
