"""Running a study: every variant tracks every trace, then the tables and figures are written.

Estimators are fed by :func:`mrisim.estimators.feed.track`, the acquisition loop's rule:
before ``predict(t)`` an estimator gets every sample whose arrival time is not
after ``t`` (with 1e-9 s of tolerance). The prediction times are the sample
times, so with the default latency of one period the horizon is one sample.
With ``predict_every: n`` (default 1) only every n-th sample time is predicted
and scored (:func:`~mrisim.experiments.traces.subsample_trace`): the estimators still
get every sample, so each prediction is what it would have been in a
per-sample run except for the warm start (a window solver starts from a state
n samples old). The criteria are means over time, estimated from a systematic
1-in-n sample of it; the convergence time is resolved to n periods.

The tracking jobs, one per trace and variant, go through
:func:`mrisim.experiments.parallel.parallel_map` keyed by ``(trace, label, value)``: in this
process, in local worker processes, or on a dask.distributed cluster
(``scheduler=ADDRESS``). Every result is looked up by its key, never by its
place in a list.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from numpy.typing import NDArray

from mrisim.estimators import EstimatorSpec, build_estimator
from mrisim.estimators.feed import track
from mrisim.experiments.parallel import parallel_map, worker_count
from mrisim.experiments.study.criteria import Estimates, criteria_row
from mrisim.experiments.study.figures import tracking_figures, tradeoff_figure
from mrisim.experiments.study.report import (
    format_criteria_table,
    json_safe,
    readme_section,
    study_summary,
    write_criteria_csv,
)
from mrisim.experiments.study.spec import EstimatorVariant, ResultKey, load_study, study_variants
from mrisim.experiments.traces import simulate_traces, subsample_trace, tracker_samples
from mrisim.output import atomic_output_dir, check_output_dir
from mrisim.run.folder import write_json
from mrisim.tracker.samples import TrackerSetup

__all__ = ["run_study", "track_variant"]


def track_variant(
    estimator: EstimatorSpec,
    search_dir: Path | None,
    setup: TrackerSetup,
    t_s: NDArray,
    y: NDArray,
    times_s: NDArray,
) -> Estimates:
    """One tracking job: build the estimator, feed it the trace's samples, predict at ``times_s``.

    Runs in a worker (a local process or a dask worker): it gets arrays and a
    validated spec, and rebuilds the samples itself.
    """
    samples = tracker_samples(t_s, y, setup.latency_s)
    return track(build_estimator(estimator, search_dir=search_dir), setup, samples, times_s)


def _job_cost(variant: EstimatorVariant) -> float:
    """Rough relative cost, to start the slowest jobs first."""
    if variant.param == "window" and isinstance(variant.value, int | float):
        return float(variant.value) ** 1.5
    return 1.0


def run_study(
    path: str | Path,
    *,
    out_dir: Path | None = None,
    workers: int | None = None,
    progress: bool = True,
    scheduler: str | None = None,
) -> dict:
    """Run a study file and write its tables and figures.

    Parameters
    ----------
    path : str or Path
        Study YAML file.
    out_dir : Path, optional
        Output folder; default the file's ``output`` key (relative to the
        file), else ``results/NAME``. Replaced atomically: it appears complete
        or is left as it was.
    workers : int, optional
        Local worker processes (default: all cores); 1 runs in this process.
    progress : bool
        Show a progress bar and print the table, the wall time and settings per second.
    scheduler : str, optional
        Address of a running dask.distributed scheduler to run the tracking
        jobs on instead of local processes.

    Returns
    -------
    dict
        The summary written to ``criteria.json``.

    Raises
    ------
    MrisimInputError
        A bad study file, before anything is run or written.
    """
    t_start = time.perf_counter()
    spec = load_study(path)
    out = Path(out_dir) if out_dir is not None else spec.output_dir()
    where = "--out" if out_dir is not None else f"{spec.source}: output"
    check_output_dir(out, where=where)  # before any tracking is done
    variants = study_variants(spec)
    traces = simulate_traces(spec)
    strides = sorted({v.predict_every for v in variants})
    scored = {tr.name: {n: subsample_trace(tr, n) for n in strides} for tr in traces}
    jobs: list[tuple[ResultKey, tuple[Any, ...]]] = [
        (
            (tr.name, v.label, v.value),
            (
                v.estimator,
                spec.base_dir,
                tr.setup,
                tr.t_s,
                tr.y,
                scored[tr.name][v.predict_every].t_s,
            ),
        )
        for tr in traces
        for v in variants
    ]
    cost = {v.key: _job_cost(v) for v in variants}
    jobs.sort(key=lambda job: -cost[job[0][1:]])
    n_workers = worker_count(workers, len(jobs)) if scheduler is None else None
    t_track = time.perf_counter()
    results: dict[ResultKey, Estimates] = dict(
        parallel_map(
            track_variant,
            jobs,
            scheduler=scheduler,
            workers=workers,
            progress=progress,
            desc=f"study {spec.name}",
        )
    )
    track_s = time.perf_counter() - t_track
    rows = {
        (tr.name, v.label, v.value): criteria_row(
            scored[tr.name][v.predict_every],
            v,
            results[(tr.name, v.label, v.value)],
            spec.criteria,
        )
        for tr in traces
        for v in variants
    }
    ordered = [rows[(tr.name, v.label, v.value)] for tr in traces for v in variants]
    with atomic_output_dir(out, kind="study", where=where) as tmp:
        write_criteria_csv(tmp / "criteria.csv", ordered)
        tradeoff_figure(tmp / "tradeoff.png", spec, variants, rows)
        plots = tracking_figures(tmp, spec, scored, results, rows)
        wall_s = time.perf_counter() - t_start
        summary = study_summary(
            spec,
            traces,
            ordered,
            ["tradeoff.png", *plots],
            wall_s=wall_s,
            track_s=track_s,
            workers=n_workers,
            scheduler=scheduler,
        )
        write_json(tmp / "criteria.json", json_safe(summary))
        (tmp / "README_section.md").write_text(readme_section(spec, summary, out.name))
    if progress:
        where = f"{n_workers} workers" if scheduler is None else f"scheduler {scheduler}"
        print(format_criteria_table(summary["rows"]), file=sys.stderr)
        print(
            f"[study {spec.name}] {len(jobs)} settings in {wall_s:.1f} s wall "
            f"({summary['settings_per_s']:.3f} settings/s, {where}) -> {out}",
            file=sys.stderr,
        )
    return summary
