"""The latency study: pose error against prediction horizon, tuned on one recording.

``mrisim latency FILE`` (:func:`run_latency`) tracks every trace with every
estimator, predicting 1 to N spokes ahead, after tuning each estimator's
parameters on one real recording (the protocol in
:mod:`mrisim.experiments.latency.run`), and images a
small scenario at three latencies. See docs/sweeps-and-studies.md.
"""

from mrisim.experiments.latency.run import run_latency
from mrisim.experiments.latency.spec import LatencySpec, load_latency

__all__ = ["LatencySpec", "load_latency", "run_latency"]
