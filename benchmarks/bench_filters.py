"""Per-step time of the filter estimators: one ``update`` plus one ``predict``.

Usage::

    python benchmarks/bench_filters.py [--steps 2000] [--dropout 0.0] [--rounds 3] [--json]

Each estimator runs on the same tracker samples (default tracker: 4 points,
2 vectors, 0.1 mm, one sample per 5 ms) of a slow 20-degree turn; every step
is timed on its own with ``time.perf_counter`` and the median and 95th
percentile are printed in milliseconds. The estimators are run in turn,
``--rounds`` times over (interleaved, so that a change in the machine's load
touches all of them alike), and each one's median is taken over all its
steps.

Targets (the project's ratio rule, measured in this one run): every filter
(``imm``, ``imm_ca``, ``adaptive``) at most 3 times the UKF's median step;
the Hankel-based ``hankel_kalman`` by the Hankel rule, its warm median at
w = 30 within one TR (5 ms) and at most 2 ms, printed beside ``hankel``'s.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
from scipy.spatial.transform import Rotation

from mrisim.estimators import build_estimator
from mrisim.tracker.model import TrackerConfig, simulate_tracking

#: (label, kind, params) of the estimators timed.
ESTIMATORS = (
    ("static", "static", {}),
    ("ukf", "ukf", {}),
    ("kalman_cv", "kalman_cv", {}),
    ("imm", "imm", {}),
    ("imm_ca", "imm", {"models": ["still", "cv", "ca"]}),
    ("adaptive", "adaptive", {}),
    ("hankel", "hankel", {"window": 30}),
    ("hankel_kalman", "hankel_kalman", {"window": 30}),
)
#: Filters held to at most this many UKF steps.
FILTER_RATIO = 3.0
#: Hankel-based estimators' warm median at w = 30 (ms).
HANKEL_MS = 2.0


class SlowTurn:
    """A 20-degree turn about a tilted axis and a 4 mm shift over the run."""

    def __init__(self, duration_s: float) -> None:
        self.duration_s = duration_s

    def rotations_translations(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        frac = np.clip(np.asarray(t_s) / self.duration_s, 0.0, 1.0)
        axis = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
        rot = Rotation.from_rotvec(np.outer(np.radians(20.0) * frac, axis)).as_matrix()
        return rot.reshape(-1, 3, 3), np.outer(frac, [3.0, -2.0, 1.0])


def time_estimator(kind: str, params: dict, setup, samples, period_s: float) -> np.ndarray:
    """Seconds per step (update of one sample, then predict one period ahead)."""
    est = build_estimator(kind, params)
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
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args(argv)

    cfg = TrackerConfig(dropout_probability=args.dropout)
    duration_s = (args.steps - 1) * cfg.period_s
    setup, samples = simulate_tracking(
        SlowTurn(duration_s), cfg, duration_s, np.random.default_rng(args.seed)
    )
    times: dict[str, list[np.ndarray]] = {label: [] for label, _, _ in ESTIMATORS}
    for _label, kind, params in ESTIMATORS:
        time_estimator(kind, params, setup, samples[:50], cfg.period_s)  # warm-up
    for _ in range(args.rounds):
        for label, kind, params in ESTIMATORS:
            times[label].append(time_estimator(kind, params, setup, samples, cfg.period_s) * 1e3)
    results = {}
    for label, _, _ in ESTIMATORS:
        t_ms = np.concatenate(times[label])
        # A window estimator's first w steps are warm-up (static fits): not its step.
        warm = t_ms.reshape(args.rounds, -1)[:, 60:].ravel() if "hankel" in label else t_ms
        results[label] = {
            "median_ms": float(np.median(warm)),
            "p95_ms": float(np.percentile(warm, 95)),
            "steps": len(warm),
        }
    ukf = results["ukf"]["median_ms"]
    for label, r in results.items():
        r["ratio_to_ukf"] = r["median_ms"] / ukf
        if label in ("imm", "imm_ca", "adaptive"):
            r["target"] = f"<= {FILTER_RATIO:g} x ukf"
            r["meets_target"] = r["ratio_to_ukf"] <= FILTER_RATIO
        elif label == "hankel_kalman":
            r["target"] = f"warm median <= {HANKEL_MS:g} ms at w = 30"
            r["meets_target"] = r["median_ms"] <= HANKEL_MS
    report = {
        "steps": args.steps,
        "rounds": args.rounds,
        "dropout": args.dropout,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "results": results,
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"per-step time (update + predict), {args.steps} steps, dropout {args.dropout}")
        print(f"{'estimator':<15}{'median ms':>10}{'p95 ms':>10}{'x ukf':>8}  target")
        for name, r in results.items():
            met = (
                ""
                if "target" not in r
                else f"{r['target']}: {'met' if r['meets_target'] else 'NOT met'}"
            )
            cols = f"{r['median_ms']:>10.3f}{r['p95_ms']:>10.3f}{r['ratio_to_ukf']:>8.2f}"
            print(f"{name:<15}{cols}  {met}")
    return report


if __name__ == "__main__":
    main()
