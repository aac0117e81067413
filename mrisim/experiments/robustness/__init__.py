"""Robustness studies: each estimator's errors and NRMSE as each realism factor grows.

A robustness study runs one base scenario (imaging included) for every value
of every factor (one tracker key at a time: correlated noise, outliers,
dropouts, occlusions, calibration error, latency and its jitter, ...) and
every tracker preset, over the same seeds, and checks targets such as "5%
dropout costs at most 1.5x". One module per stage:

- :mod:`~mrisim.experiments.robustness.spec`: the study file and its validation;
- :mod:`~mrisim.experiments.robustness.run`: the points, the runs, the occlusion-recovery check;
- :mod:`~mrisim.experiments.robustness.report`: the summary over seeds, targets, rankings,
  README section;
- :mod:`~mrisim.experiments.robustness.figures`: the figures.
"""

from mrisim.experiments.robustness.run import run_robustness, study_points
from mrisim.experiments.robustness.spec import RobustnessSpec, load_robustness

__all__ = ["RobustnessSpec", "load_robustness", "run_robustness", "study_points"]
