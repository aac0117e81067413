"""Wall time of a scenario split into its phases, as medians of several runs.

Usage::

    python benchmarks/bench_pipeline.py [SCENARIO] [--repeats 5] [--json]

Phases: ``prepare`` (phantom, trajectory, truth, tracker samples, finufft
plans), ``gold`` (the gold standard's analytic k-space and reconstruction),
``loop:NAME`` (each estimator's spoke loop, which evaluates the phantom's
k-space spoke by spoke), ``recon`` (one reconstruction), ``kspace`` (the
phantom's k-space on the whole trajectory at once, for scale) and ``total``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mrisim.run.builder import build_estimators, prepare
from mrisim.scanner.scanner import acquire
from mrisim.scenario import load_scenario

DEFAULT = Path(__file__).resolve().parents[1] / "scenarios" / "quickstart.yaml"


def one_run(path: Path) -> dict[str, float]:
    """Times (s) of each phase of one run of the scenario at ``path``."""
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    scenario = load_scenario(path)
    prep = prepare(scenario)
    estimators = build_estimators(scenario, prep.motion)
    times["prepare"] = time.perf_counter() - t0

    t = time.perf_counter()
    gold_k = prep.phantom.kspace(prep.kx, prep.ky)
    times["kspace"] = time.perf_counter() - t
    t = time.perf_counter()
    prep.reconstructor.reconstruct(gold_k)
    times["recon"] = time.perf_counter() - t
    times["gold"] = times["kspace"] + times["recon"]

    for label, est in estimators.items():
        t = time.perf_counter()
        acq = acquire(
            prep.physics,
            prep.kx,
            prep.ky,
            prep.spoke_times_s,
            prep.true_rotations,
            prep.true_translations_mm,
            est,
            prep.setup,
            prep.samples,
            label=label,
        )
        times[f"loop:{label}"] = time.perf_counter() - t
        prep.reconstructor.reconstruct(acq.kspace)
    times["total"] = time.perf_counter() - t0
    return times


def main() -> None:
    """Run the benchmark and print a table (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", type=Path, default=DEFAULT)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    runs = [one_run(args.scenario) for _ in range(args.repeats)]
    medians = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
    if args.json:
        print(json.dumps({"scenario": str(args.scenario), "median_s": medians}, indent=2))
        return
    print(f"{args.scenario.name}: median of {args.repeats} runs")
    for key, value in medians.items():
        print(f"  {key:<16}{value * 1e3:>10.1f} ms")


if __name__ == "__main__":
    main()
