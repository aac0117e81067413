"""Experiments: many runs or tracking passes from one file, through one runner.

- :mod:`~mrisim.experiments.runner`: the ``Experiment`` protocol and
  :func:`~mrisim.experiments.runner.run_experiment`, which every kind goes through
  (timer, output folder, jobs through the one parallel map,
  :mod:`mrisim.parallel`, rows, atomic write);
- :mod:`~mrisim.experiments.points`: one scenario point into metric rows (sweeps,
  robustness studies);
- :mod:`~mrisim.experiments.traces`: one tracking-only simulation (tracking and
  latency studies);
- :mod:`~mrisim.experiments.statistics`: seed statistics;
- :mod:`~mrisim.experiments.deprecation`: the one-line notice of an old spelling;
- one subpackage per kind, each a ``spec`` (the file) and a ``run`` (its
  ``Experiment``): :mod:`~mrisim.experiments.sweep`, :mod:`~mrisim.experiments.study`,
  :mod:`~mrisim.experiments.robustness`, :mod:`~mrisim.experiments.latency`.
"""
