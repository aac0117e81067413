"""The Hankel estimator's step against the UKF's, per window length, interleaved step by step.

Usage::

    python benchmarks/bench_hankel_step.py [--windows 10 30 60 100] [--steps 300] [--check] [--json]

One row of issue 27's table: the warm median per step (one ``update``, then
``predict`` one period ahead) of ``hankel`` at each window length ``w``, over
the UKF's median step on the same samples (``bench_filters.py``'s slow turn,
default tracker). Every sample is fed to the UKF and to each Hankel estimator
in turn, so that all of them share the machine's load alike; the first ``w +
10`` steps of a window (its warm-up) are not counted. Times are the
process's CPU time (single-threaded work: on a shared machine wall time counts
the others' work too). Goals: ``w = 30`` at most 1.5x and ``w = 100`` at most
5x the UKF; ``--check`` exits 1 when a ratio is over its goal. BLAS runs
single-threaded, as the ``mrisim`` command runs it.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_filters import SlowTurn  # noqa: E402

from mrisim.estimators import build_estimator  # noqa: E402
from mrisim.tracker.model import TrackerConfig, simulate_tracking  # noqa: E402

#: Goals of issue 27's table: Hankel's warm median step over the UKF's, by window length.
GOALS = {30: 1.5, 100: 5.0}


def run(windows: list[int], steps: int, seed: int = 0) -> dict:
    """Median step (ms) of the UKF and of ``hankel`` at each window, and their ratios."""
    cfg = TrackerConfig()
    n = max(windows) + 10 + steps
    duration_s = (n - 1) * cfg.period_s
    setup, samples = simulate_tracking(
        SlowTurn(duration_s), cfg, duration_s, np.random.default_rng(seed)
    )
    labels = ["ukf", *(f"hankel w={w}" for w in windows)]
    estimators = [build_estimator("ukf", {})]
    estimators += [build_estimator("hankel", {"window": w}) for w in windows]
    for est in estimators:
        est.reset(setup)  # compiles or loads the numba kernels outside the timed steps
    times = np.empty((len(estimators), len(samples)))
    for k, sample in enumerate(samples):
        for i, est in enumerate(estimators):
            t0 = time.process_time()
            est.update(sample)
            est.predict(sample.t_s + cfg.period_s)
            times[i, k] = time.process_time() - t0
    skip = max(windows) + 10
    medians = {label: float(np.median(times[i, skip:])) * 1e3 for i, label in enumerate(labels)}
    ukf = medians["ukf"]
    ratios = {w: medians[f"hankel w={w}"] / ukf for w in windows}
    return {"steps": len(samples) - skip, "median_ms": medians, "ratio_to_ukf": ratios}


def main() -> None:
    """Run, print the table, and with ``--check`` exit 1 over a goal."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--windows", type=int, nargs="+", default=[10, 30, 60, 100])
    p.add_argument("--steps", type=int, default=300, help="timed steps per estimator")
    p.add_argument("--check", action="store_true", help="exit 1 when a ratio is over its goal")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    out = run(args.windows, args.steps)
    over = [
        w for w, goal in GOALS.items() if w in out["ratio_to_ukf"] and out["ratio_to_ukf"][w] > goal
    ]
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"warm median per step (update + predict), {out['steps']} steps, CPU time")
        print(f"{'':<14}{'median ms':>10}{'x ukf':>8}  goal")
        print(f"{'ukf':<14}{out['median_ms']['ukf']:>10.3f}{1.0:>8.2f}")
        for w, ratio in out["ratio_to_ukf"].items():
            goal = f"<= {GOALS[w]:g}" if w in GOALS else ""
            label = f"hankel w={w}"
            print(f"{label:<14}{out['median_ms'][label]:>10.3f}{ratio:>8.2f}  {goal}")
        for w in over:
            print(
                f"over its goal: hankel w={w} = {out['ratio_to_ukf'][w]:.2f} x ukf > {GOALS[w]:g}"
            )
    if args.check and over:
        sys.exit(1)


if __name__ == "__main__":
    main()
