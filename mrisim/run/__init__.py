"""One scenario run: built from the scenario, run, scored, written.

- :mod:`~mrisim.run.builder`: the one place that builds a run from a scenario
  (and the door to scenario files for the rest of the package);
- :mod:`~mrisim.run.simulation`: the run from plain inputs (every estimator's
  scan, reconstruction and scores);
- :mod:`~mrisim.run.hybrid`: the retrospective pass after the scan;
- :mod:`~mrisim.run.metrics`: NRMSE, SSIM, pose errors, step times;
- :mod:`~mrisim.run.folder`: the run folder and ``results.h5``;
- :mod:`~mrisim.run.figures`: the comparison and pose figures;
- :mod:`~mrisim.run.resources`: the memory and disk a run will need, checked before it starts.
"""
