"""Per-step time of the filter estimators: one ``update`` plus one ``predict``.

Usage::

    python benchmarks/bench_filters.py [--steps 2000] [--dropout 0.0] [--json]

Each estimator runs on the same tracker samples (default tracker: 4 points,
2 vectors, 0.1 mm, one sample per 5 ms) of a slow 20-degree turn; every step
is timed on its own with ``time.perf_counter`` and the median and 95th
percentile are printed in milliseconds. ``static`` is the reference.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
from scipy.spatial.transform import Rotation

from mrisim.estimators import build_estimator
from mrisim.tracking import TrackerConfig, simulate_tracking

ESTIMATORS = ("static", "ukf", "kalman_cv")


class SlowTurn:
    """A 20-degree turn about a tilted axis and a 4 mm shift over the run."""

    def __init__(self, duration_s: float) -> None:
        self.duration_s = duration_s

    def rotations_translations(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        frac = np.clip(np.asarray(t_s) / self.duration_s, 0.0, 1.0)
        axis = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
        rot = Rotation.from_rotvec(np.outer(np.radians(20.0) * frac, axis)).as_matrix()
        return rot.reshape(-1, 3, 3), np.outer(frac, [3.0, -2.0, 1.0])


def time_estimator(name: str, setup, samples, period_s: float) -> np.ndarray:
    """Seconds per step (update of one sample, then predict one period ahead)."""
    est = build_estimator(name)
    est.reset(setup)
    times = np.empty(len(samples))
    for k, s in enumerate(samples):
        t0 = time.perf_counter()
        est.update(s)
        est.predict(s.t_s + period_s)
        times[k] = time.perf_counter() - t0
    return times


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="samples per estimator")
    parser.add_argument("--dropout", type=float, default=0.0, help="per-entry dropout probability")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args(argv)

    cfg = TrackerConfig(dropout_probability=args.dropout)
    duration_s = (args.steps - 1) * cfg.period_s
    setup, samples = simulate_tracking(
        SlowTurn(duration_s), cfg, duration_s, np.random.default_rng(args.seed)
    )
    results = {}
    for name in ESTIMATORS:
        time_estimator(name, setup, samples[:50], cfg.period_s)  # warm-up
        t_ms = time_estimator(name, setup, samples, cfg.period_s) * 1e3
        results[name] = {
            "median_ms": float(np.median(t_ms)),
            "p95_ms": float(np.percentile(t_ms, 95)),
            "steps": len(t_ms),
        }
    report = {
        "steps": args.steps,
        "dropout": args.dropout,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "results": results,
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"per-step time (update + predict), {args.steps} steps, dropout {args.dropout}")
        print(f"{'estimator':<12}{'median ms':>12}{'p95 ms':>10}")
        for name, r in results.items():
            print(f"{name:<12}{r['median_ms']:>12.3f}{r['p95_ms']:>10.3f}")
    return report


if __name__ == "__main__":
    main()
