"""Cost of a tracking study, measured on a slice and extrapolated to the full study.

Usage::

    python benchmarks/bench_study.py [--study scenarios/studies/paper_fig1.yaml]
                                     [--seconds 10] [--json]

Every variant of the study runs (through :func:`mrisim.estimators.feed.track`, the same
feeding rule as the study) over the first ``--seconds`` of the study's first
trace, which includes a movement for the committed study, predicting at the
study's times (every ``predict_every``-th sample). The table gives the
median and 95th-percentile step (one ``predict`` and the ``update`` calls
since the previous one, ms) and
the extrapolated CPU time of the full study (all traces, all samples); the
last line divides it by the cores to estimate the wall time.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from mrisim.estimators import build_estimator
from mrisim.estimators.feed import track
from mrisim.experiments.study import load_study, simulate_trace, study_variants, tracker_samples

DEFAULT_STUDY = Path(__file__).parents[1] / "scenarios" / "studies" / "paper_fig1.yaml"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path, default=DEFAULT_STUDY)
    parser.add_argument("--seconds", type=float, default=10.0, help="trace slice to time (s)")
    parser.add_argument("--only", action="append", help="time only this estimator label")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args(argv)

    spec = load_study(args.study)
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed).spawn(1)[0])
    data = simulate_trace(spec, 0, rng)
    n = int(np.searchsorted(data.t_s, args.seconds + 1e-9))
    samples = tracker_samples(data.t_s[:n], data.y, data.setup.latency_s)
    n_full = data.t_s.size * len(spec.traces)
    rows = []
    if not args.json:
        print(
            f"{args.study.name}: {n} samples timed per setting (predicting at one in "
            f"{spec.predict_every}); the full study has {n_full}"
        )
        print(f"{'estimator':<10} {'value':>7} {'median ms':>10} {'p95 ms':>8} {'full CPU s':>11}")
    for v in study_variants(spec):
        if args.only and v.label not in args.only:
            continue
        t0 = time.perf_counter()
        times = data.t_s[:n][:: v.predict_every]
        estimator = build_estimator(v.estimator, search_dir=spec.base_dir)
        _, _, step_ms = track(estimator, data.setup, samples, times)
        wall = time.perf_counter() - t0
        rows.append(
            {
                "estimator": v.label,
                "value": v.value_text,
                "step_median_ms": float(np.median(step_ms)),
                "step_p95_ms": float(np.percentile(step_ms, 95)),
                "full_study_cpu_s": wall / n * n_full,
            }
        )
        if not args.json:
            r = rows[-1]
            print(
                f"{r['estimator']:<10} {r['value']:>7} {r['step_median_ms']:>10.3f} "
                f"{r['step_p95_ms']:>8.3f} {r['full_study_cpu_s']:>11.1f}",
                flush=True,
            )
    cores = os.cpu_count() or 1
    total = sum(r["full_study_cpu_s"] for r in rows)
    out = {
        "study": str(args.study),
        "slice_s": args.seconds,
        "samples_timed": n,
        "samples_full_study_per_setting": n_full,
        "rows": rows,
        "full_study_cpu_s": total,
        "cores": cores,
        "full_study_wall_estimate_s": total / cores,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return out
    print(
        f"timed settings: {total:.0f} CPU s, about {total / cores:.0f} s wall on {cores} cores "
        "(tracking only; add the criteria and figures, a few seconds)"
    )
    return out


if __name__ == "__main__":
    main()
