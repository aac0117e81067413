"""Running a study: every variant tracks every trace, then the tables and figures are written.

Estimators are fed by :func:`mrisim.estimators.feed.track`, the acquisition loop's rule:
before ``predict(t)`` an estimator gets every sample whose arrival time is not
after ``t`` (with 1e-9 s of tolerance). The prediction times are the sample
times, so with the default latency of one period the horizon is one sample.
With ``predict_every: n`` (default 1) only every n-th sample time is predicted
and scored (:func:`~mrisim.experiments.study.traces.subsample_trace`): the estimators still
get every sample, so each prediction is what it would have been in a
per-sample run except for the warm start (a window solver starts from a state
n samples old). The criteria are means over time, estimated from a systematic
1-in-n sample of it; the convergence time is resolved to n periods.

The tracking jobs, one per trace and variant, go through the one runner
(:func:`mrisim.experiments.runner.run_experiment`) keyed by ``(trace, label, value)``: in this
process, in local worker processes, or on a dask.distributed cluster
(``scheduler=ADDRESS``). Every result is looked up by its key, never by its
place in a list.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Generator, Sequence
from pathlib import Path
from typing import Any, ClassVar

from numpy.typing import NDArray

from mrisim.estimators import EstimatorSpec, build_estimator
from mrisim.estimators.feed import track
from mrisim.experiments.runner import (
    Batch,
    FileExperiment,
    Results,
    RunContext,
)
from mrisim.experiments.study.criteria import CriteriaRow, Estimates, criteria_row
from mrisim.experiments.study.figures import tracking_figures, tradeoff_figure
from mrisim.experiments.study.report import (
    format_criteria_table,
    json_safe,
    readme_section,
    study_summary,
    write_criteria_csv,
)
from mrisim.experiments.study.spec import (
    EstimatorVariant,
    ResultKey,
    StudySpec,
    load_study,
    study_variants,
)
from mrisim.experiments.study.traces import simulate_traces, subsample_trace
from mrisim.experiments.traces import tracker_samples
from mrisim.parallel import longest_first
from mrisim.run.folder import write_json
from mrisim.tracker.samples import TrackerSetup

__all__ = ["StudyExperiment", "run_study", "track_variant"]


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


class StudyExperiment(FileExperiment):
    """A tracking study as :func:`~mrisim.experiments.runner.run_experiment` runs it."""

    kind: ClassVar[str] = "study"
    loader = staticmethod(load_study)

    def __init__(self, spec: StudySpec):
        super().__init__(spec)
        self.results: dict[ResultKey, Estimates] = {}

    def batches(self, ctx: RunContext) -> Generator[Batch, Results, None]:
        """One tracking job per trace and variant, the slowest first."""
        spec = self.spec
        self.variants = study_variants(spec)
        self.traces = simulate_traces(spec)
        strides = sorted({v.predict_every for v in self.variants})
        self.scored = {tr.name: {n: subsample_trace(tr, n) for n in strides} for tr in self.traces}
        jobs: list[tuple[ResultKey, tuple[Any, ...]]] = [
            (
                (tr.name, v.label, v.value),
                (
                    v.estimator,
                    spec.base_dir,
                    tr.setup,
                    tr.t_s,
                    tr.y,
                    self.scored[tr.name][v.predict_every].t_s,
                ),
            )
            for tr in self.traces
            for v in self.variants
        ]
        cost = {v.key: _job_cost(v) for v in self.variants}
        jobs = longest_first(jobs, lambda key: cost[key[1:]])
        t_track = time.perf_counter()
        self.results = yield Batch(track_variant, jobs, f"study {spec.name}")  # type: ignore[assignment]
        self.track_s = time.perf_counter() - t_track
        self.n_jobs = len(jobs)

    def rows(self) -> list[CriteriaRow]:
        """One criteria row per trace and variant, in file order."""
        by_key = {
            (tr.name, v.label, v.value): criteria_row(
                self.scored[tr.name][v.predict_every],
                v,
                self.results[(tr.name, v.label, v.value)],
                self.spec.criteria,
            )
            for tr in self.traces
            for v in self.variants
        }
        self.by_key = {key: row.as_dict() for key, row in by_key.items()}
        return [by_key[(tr.name, v.label, v.value)] for tr in self.traces for v in self.variants]

    def write(self, folder: Path, rows: Sequence[Any], ctx: RunContext) -> dict:
        """``criteria.csv``, the figures, ``criteria.json`` and ``README_section.md``."""
        spec = self.spec
        table = [row.as_dict() for row in rows]
        write_criteria_csv(folder / "criteria.csv", table)
        tradeoff_figure(folder / "tradeoff.png", spec, self.variants, self.by_key)
        plots = tracking_figures(folder, spec, self.scored, self.results, self.by_key)
        summary = study_summary(
            spec,
            self.traces,
            table,
            ["tradeoff.png", *plots],
            wall_s=ctx.wall_s(),
            track_s=self.track_s,
            workers=ctx.worker_count(self.n_jobs),
            scheduler=ctx.scheduler,
        )
        write_json(folder / "criteria.json", json_safe(summary))
        (folder / "README_section.md").write_text(readme_section(spec, summary, ctx.out.name))
        if ctx.progress:
            print(format_criteria_table(summary["rows"]), file=sys.stderr)
        return summary

    def closing_line(self, rows: Sequence[Any], result: dict, ctx: RunContext) -> str:
        """Settings run and their rate."""
        return (
            f"{self.n_jobs} settings ({result['settings_per_s']:.3f} settings/s, "
            f"{ctx.where_run(self.n_jobs)})"
        )


#: Run a study file and write its tables and figures; returns the summary written to
#: ``criteria.json`` (:func:`~mrisim.experiments.runner.run_file`).
run_study = StudyExperiment.run
