"""The tracker: what it hands an estimator, and the simulator that makes it.

- :mod:`~mrisim.tracker.samples`: ``TrackerSetup``, ``TrackerSample`` and the
  observation matrix (the data half of the estimator contract; numpy only);
- :mod:`~mrisim.tracker.model`: ground truth to noisy, delayed samples;
- :mod:`~mrisim.tracker.noise`, :mod:`~mrisim.tracker.loss`,
  :mod:`~mrisim.tracker.timing`, :mod:`~mrisim.tracker.calibration`: a real
  tracker's faults;
- :mod:`~mrisim.tracker.spec`, :mod:`~mrisim.tracker.presets`: the scenario's
  tracker block and ``trackers/*.yaml``.

This file imports nothing: an estimator that imports ``mrisim.tracker.samples``
loads no simulator.
"""
