"""Running a robustness study: every point (factor value or preset, seed) is one scenario run.

The points are built from the base scenario with the sweep's dotted keys
(:func:`mrisim.experiments.sweep.apply_override`), validated all at once before any is
run, de-duplicated (the clean run is shared by every factor whose first
value is the base's) and run by the one runner
(:func:`mrisim.experiments.runner.run_experiment`) with the one point worker
(:func:`mrisim.experiments.points.run_point`), keyed by the scenario itself.
The occlusion-recovery check (:class:`~mrisim.experiments.robustness.spec.RecoverySpec`)
runs tracking-only jobs in a second batch. Everything is written atomically into the output
folder: ``table.csv``, ``summary.json``, one figure per factor,
``presets.png``, ``recovery.png`` and ``robustness_section.md`` (its section of
``results/README.md``).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Generator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from mrisim.config import load_yaml
from mrisim.experiments.points import PointResult, run_point
from mrisim.experiments.robustness.figures import factor_figure, preset_figure, recovery_figure
from mrisim.experiments.robustness.report import readme_section, summarise
from mrisim.experiments.robustness.spec import (
    Point,
    RecoverySpec,
    RobustnessSpec,
    estimator_labels,
    factor_x,
    load_robustness,
    study_points,
)
from mrisim.experiments.runner import (
    Batch,
    FileExperiment,
    Results,
    RunContext,
)
from mrisim.run.builder import parse_scenario
from mrisim.run.folder import write_json
from mrisim.run.metrics import METRIC_COLUMNS

__all__ = [
    "RobustnessRow",
    "RobustnessExperiment",
    "run_robustness",
    "recovery_time_s",
    "TABLE_COLUMNS",
]

#: Columns of ``table.csv`` before the metrics.
TABLE_COLUMNS = ("group", "key", "value", "x", "seed", "estimator", *METRIC_COLUMNS)


# --------------------------------------------------------------------------- recovery


def recovery_time_s(
    times_s: np.ndarray, rot_err_deg: np.ndarray, spec: RecoverySpec, period_s: float
) -> tuple[float, float, float]:
    """Time from the burst's end until the smoothed error stays within tolerance.

    Returns ``(recovery_s, level_before_deg, level_after_deg)``; ``inf`` when
    the error never settles. The levels are the 95th percentiles of the
    smoothed error over the 0.3 s before the burst and over the last 0.3 s;
    the tolerance is ``factor`` times the level before plus ``slack_deg``.
    """
    n_avg = max(int(round(spec.smooth_ms / 1e3 / period_s)), 1)
    smooth = np.convolve(rot_err_deg, np.ones(n_avg) / n_avg, mode="same")
    end = spec.burst_start_s + spec.burst_s
    still = (times_s >= spec.burst_start_s - 0.3) & (times_s < spec.burst_start_s)
    before = np.percentile(smooth[still], 95)
    after = np.percentile(smooth[times_s >= times_s[-1] - 0.3], 95)
    tol = spec.factor * before + spec.slack_deg
    late = times_s >= end
    bad = np.flatnonzero(late & (smooth > tol))
    if bad.size == 0:
        return 0.0, float(before), float(after)
    last_bad = bad[-1]
    if times_s[last_bad] >= times_s[-1] - 0.3 * 0.5:
        return float("inf"), float(before), float(after)
    return float(times_s[last_bad + 1] - end), float(before), float(after)


def _run_recovery(
    scenario_data: dict[str, Any], base_dir: str, source: str, spec: RecoverySpec, label: str
) -> tuple[float, float, float]:
    """Worker: one estimator on the held head with an occlusion burst -> recovery figures."""
    from mrisim.estimators import build_estimator
    from mrisim.estimators.feed import track
    from mrisim.motion.components import StepMotion
    from mrisim.motion.model import build_motion
    from mrisim.run.metrics import pose_errors
    from mrisim.tracker.model import simulate_tracking
    from mrisim.tracker.samples import TrackerSample

    scenario = parse_scenario(scenario_data, source=source, base_dir=Path(base_dir))
    tr_s = scenario.acquisition.tr_ms / 1e3
    turn = StepMotion(
        onset_s=spec.burst_start_s + spec.burst_s / 4,
        ramp_s=spec.burst_s / 2,
        rot_deg=(0.0, 0.0, spec.hold_deg),
        translation_mm=(1.0, 0.0, 0.0),
    )
    rng = np.random.default_rng(scenario.seed)
    motion = build_motion([turn], duration_s=spec.duration_s, rng=rng)
    config = scenario.tracker.to_config(scenario.acquisition.tr_ms)
    setup, samples = simulate_tracking(motion, config, spec.duration_s, rng)
    end = spec.burst_start_s + spec.burst_s
    empty = np.full(samples[0].y.shape, np.nan)
    samples = [
        TrackerSample(s.t_s, s.arrival_s, empty) if spec.burst_start_s <= s.t_s < end else s
        for s in samples
    ]
    times = np.arange(0.0, spec.duration_s + 1e-9, tr_s)
    index = next(i for i, e in enumerate(scenario.estimators) if e.label == label)
    est = build_estimator(scenario.estimators[index], truth=motion, search_dir=Path(base_dir))
    rot, d = motion.rotations_translations(times)
    r_hat, d_hat, _ = track(est, setup, samples, times)
    rot_err, _ = pose_errors(r_hat, d_hat, rot, d)
    return recovery_time_s(times, rot_err, spec, tr_s)


# --------------------------------------------------------------------------- table


def _yaml_scalar(value: Any) -> str:
    return json.dumps(value)


def _fmt(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


@dataclass(frozen=True)
class RobustnessRow:
    """One row of ``table.csv``: a point, one estimator, its metrics.

    Attributes
    ----------
    group, key, value, seed
        The point (:class:`Point`).
    x : float or None
        The value as a number for the plots (:func:`factor_x`), None for a preset.
    estimator : str
        The estimator's label.
    metrics : dict
        Metric column -> value (:data:`~mrisim.run.metrics.METRIC_COLUMNS`).
    """

    group: str
    key: str
    value: Any
    x: float | None
    seed: int
    estimator: str
    metrics: dict[str, float]

    def as_dict(self) -> dict[str, Any]:
        """The row as a mapping of column -> value (what the summary reads)."""
        return {
            "group": self.group,
            "key": self.key,
            "value": self.value,
            "x": self.x,
            "seed": self.seed,
            "estimator": self.estimator,
            **self.metrics,
        }


def _table(points: list[Point], results: dict[str, PointResult]) -> list[RobustnessRow]:
    rows = []
    for p in points:
        x = None if p.value is None else factor_x(p.value)
        for label, metrics in results[p.run_key].metrics.items():
            rows.append(RobustnessRow(p.group, p.key, p.value, x, p.seed, label, metrics))
    return rows


def _write_table(path: Path, rows: list[RobustnessRow]) -> None:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(TABLE_COLUMNS)
    for row in rows:
        cells = {**row.as_dict(), "value": _yaml_scalar(row.value)}
        writer.writerow(["" if cells[c] is None else _fmt(cells[c]) for c in TABLE_COLUMNS])
    path.write_text(buf.getvalue())


class RobustnessExperiment(FileExperiment):
    """A robustness study as :func:`~mrisim.experiments.runner.run_experiment` runs it."""

    kind: ClassVar[str] = "robustness"
    loader = staticmethod(load_robustness)

    def __init__(self, spec: RobustnessSpec):
        super().__init__(spec)
        self.results: dict[str, PointResult] = {}
        self.recovery: dict[tuple[str, int], tuple[float, float, float]] = {}

    def batches(self, ctx: RunContext) -> Generator[Batch, Results, None]:
        """Every distinct scenario once; then the occlusion-recovery jobs, if any."""
        spec = self.spec
        self.points, scenarios = study_points(spec)
        base_dir = str(spec.scenario_path().parent)
        jobs = [
            (key, (sc.model_dump(mode="json"), base_dir, sc.source))
            for key, sc in scenarios.items()
        ]
        self.n_runs = len(jobs)
        self.results = yield Batch(run_point, jobs, f"robustness {spec.name}")  # type: ignore[misc]
        for result in self.results.values():
            result.raise_error()
        if spec.recovery is None:
            return
        source = f"{spec.source} (recovery)"
        base = load_yaml(spec.scenario_path(), what="scenario")
        labels = estimator_labels(base, source=source, base_dir=Path(base_dir))
        rec_jobs = [
            ((label, seed), ({**base, "seed": seed}, base_dir, source, spec.recovery, label))
            for seed in spec.seed_list
            for label in labels
        ]
        self.recovery = yield Batch(_run_recovery, rec_jobs, "recovery")  # type: ignore[misc]

    def rows(self) -> list[RobustnessRow]:
        """One row per point and estimator that ran, in the points' order."""
        return _table(self.points, self.results)

    def write(self, folder: Path, rows: Sequence[Any], ctx: RunContext) -> dict:
        """``table.csv``, the figures, ``summary.json`` and ``robustness_section.md``."""
        spec = self.spec
        _write_table(folder / "table.csv", list(rows))
        summary = summarise(spec, [r.as_dict() for r in rows], self.recovery)
        figures = []
        for factor in spec.factors:
            name = f"factor_{factor.name}.png"
            factor_figure(folder / name, factor, summary["factors"][factor.name])
            figures.append(name)
        if spec.presets:
            preset_figure(folder / "presets.png", summary["presets"])
            figures.append("presets.png")
        if self.recovery:
            recovery_figure(folder / "recovery.png", summary["recovery"], spec.recovery)
            figures.append("recovery.png")
        summary["figures"] = figures
        summary["runs"] = self.n_runs
        summary["wall_s"] = round(ctx.wall_s(), 1)
        summary["workers"] = ctx.worker_count(self.n_runs)
        write_json(folder / "summary.json", summary)
        (folder / "robustness_section.md").write_text(readme_section(spec, summary, ctx.out.name))
        return summary

    def closing_line(self, rows: Sequence[Any], result: dict, ctx: RunContext) -> str:
        """Scenario runs."""
        return f"{self.n_runs} runs ({ctx.where_run(self.n_runs)})"


#: Run a robustness study file and write its table, summary, figures and README section; returns
#: the summary written to ``summary.json`` (:func:`~mrisim.experiments.runner.run_file`).
run_robustness = RobustnessExperiment.run
