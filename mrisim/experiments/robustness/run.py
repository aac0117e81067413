"""Running a robustness study: every point (factor value or preset, seed) is one scenario run.

The points are built from the base scenario with the sweep's dotted keys
(:func:`mrisim.experiments.sweep.apply_override`), validated all at once before any is
run, de-duplicated (the clean run is shared by every factor whose first
value is the base's) and run through :func:`mrisim.experiments.parallel.parallel_map`,
keyed by the scenario itself. The occlusion-recovery check
(:class:`~mrisim.experiments.robustness.spec.RecoverySpec`) runs tracking-only jobs
through the same map. Everything is written atomically into the output
folder: ``table.csv``, ``summary.json``, one figure per factor,
``presets.png``, ``recovery.png`` and ``robustness_section.md`` (its section of
``results/README.md``).
"""

from __future__ import annotations

import copy
import csv
import io
import json
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from mrisim.config import load_yaml
from mrisim.errors import MrisimInputError
from mrisim.experiments.parallel import parallel_map, worker_count
from mrisim.experiments.robustness.figures import factor_figure, preset_figure, recovery_figure
from mrisim.experiments.robustness.report import readme_section, summarise
from mrisim.experiments.robustness.spec import (
    RecoverySpec,
    RobustnessSpec,
    factor_x,
    load_robustness,
)
from mrisim.experiments.sweep import apply_override
from mrisim.output import atomic_output_dir, check_output_dir
from mrisim.run.folder import write_json
from mrisim.run.metrics import METRIC_COLUMNS
from mrisim.scenario import Scenario, parse_scenario

__all__ = ["Point", "study_points", "run_robustness", "recovery_time_s", "TABLE_COLUMNS"]

#: Columns of ``table.csv`` before the metrics.
TABLE_COLUMNS = ("group", "key", "value", "x", "seed", "estimator", *METRIC_COLUMNS)


@dataclass(frozen=True)
class Point:
    """One run of the study and where its result is reported.

    Attributes
    ----------
    group : str
        A factor's name, or ``"preset"``.
    key : str
        The factor's scenario key, or the preset's name.
    value : object
        The factor's value (None for a preset).
    seed : int
        The scenario's seed.
    data : dict
        The scenario mapping that is run.
    run_key : str
        What identifies the run: the resolved scenario (every default filled
        in), so that equal scenarios, however written, are run once.
    """

    group: str
    key: str
    value: Any
    seed: int
    data: dict[str, Any]
    run_key: str = ""


def _estimator_entries(base: dict[str, Any], extra: list) -> list[Any]:
    return list(base.get("estimators", [])) + [e.model_dump(mode="json") for e in extra]


def study_points(spec: RobustnessSpec) -> tuple[list[Point], dict[str, Scenario]]:
    """Every point of the study and every distinct scenario, validated.

    Raises
    ------
    MrisimInputError
        A point whose scenario is invalid, naming the factor, value and seed.
    """
    source = spec.source or "<robustness>"
    base = load_yaml(spec.scenario_path(), what="scenario")
    if not isinstance(base, dict):
        raise MrisimInputError(f"{spec.scenario_path()}: a scenario must be a YAML mapping")
    points: list[Point] = []
    for factor in spec.factors:
        for value in factor.values:
            for seed in spec.seed_list:
                data = copy.deepcopy(base)
                try:
                    apply_override(data, factor.key, copy.deepcopy(value))
                except KeyError as exc:
                    raise MrisimInputError(f"{source}: factors: {exc.args[0]}") from None
                data["seed"] = seed
                data["estimators"] = _estimator_entries(base, factor.estimators)
                points.append(Point(factor.name, factor.key, value, seed, data))
    for name in spec.presets:
        for seed in spec.seed_list:
            data = copy.deepcopy(base)
            data["tracker"] = {"preset": name}
            data["seed"] = seed
            points.append(Point("preset", name, None, seed, data))
    scenarios: dict[str, Scenario] = {}
    keyed = []
    for p in points:
        where = f"{source} ({p.group} {p.key}={p.value}, seed {p.seed})"
        scenario = parse_scenario(p.data, source=where, base_dir=spec.scenario_path().parent)
        run_key = json.dumps(scenario.model_dump(mode="json"), sort_keys=True)
        scenarios.setdefault(run_key, scenario)
        keyed.append(replace(p, run_key=run_key))
    return keyed, scenarios


def _run_point(scenario_data: dict[str, Any], base_dir: str, source: str) -> dict[str, dict]:
    """Worker: one scenario -> each estimator's metrics row."""
    from mrisim.run.builder import run_scenario

    scenario = parse_scenario(scenario_data, source=source, base_dir=Path(base_dir))
    run = run_scenario(scenario, progress=False)
    return {label: res.metrics.to_row() for label, res in run.estimators.items()}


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


def _table(points: list[Point], results: dict[str, dict[str, dict]]) -> list[dict[str, Any]]:
    rows = []
    for p in points:
        for label, metrics in results[p.run_key].items():
            rows.append(
                {
                    "group": p.group,
                    "key": p.key,
                    "value": p.value,
                    "x": None if p.value is None else factor_x(p.value),
                    "seed": p.seed,
                    "estimator": label,
                    **metrics,
                }
            )
    return rows


def _write_table(path: Path, rows: list[dict[str, Any]]) -> None:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(TABLE_COLUMNS)
    for row in rows:
        cells = {**row, "value": _yaml_scalar(row["value"])}
        writer.writerow(["" if cells[c] is None else _fmt(cells[c]) for c in TABLE_COLUMNS])
    path.write_text(buf.getvalue())


def run_robustness(
    path: str | Path,
    *,
    out_dir: Path | None = None,
    workers: int | None = None,
    progress: bool = True,
    scheduler: str | None = None,
) -> dict:
    """Run a robustness study file and write its table, summary, figures and README section.

    Parameters
    ----------
    path : str or Path
        The study file.
    out_dir : Path, optional
        Output folder; default the file's ``output``, else ``results/NAME``.
        Replaced atomically.
    workers : int, optional
        Local worker processes (default: all cores); 1 runs in this process.
    progress : bool
        Show progress bars and print the summary.
    scheduler : str, optional
        Address of a dask.distributed scheduler.

    Returns
    -------
    dict
        The summary written to ``summary.json``.

    Raises
    ------
    MrisimInputError
        A bad study file or base scenario, before anything is run or written.
    """
    t_start = time.perf_counter()
    spec = load_robustness(path)
    out = Path(out_dir) if out_dir is not None else spec.output_dir()
    where = "--out" if out_dir is not None else f"{spec.source}: output"
    check_output_dir(out, where=where)  # before anything is run
    points, scenarios = study_points(spec)
    base_dir = str(spec.scenario_path().parent)
    jobs = [
        (key, (sc.model_dump(mode="json"), base_dir, sc.source)) for key, sc in scenarios.items()
    ]
    results = dict(
        parallel_map(
            _run_point,
            jobs,
            scheduler=scheduler,
            workers=workers,
            progress=progress,
            desc=f"robustness {spec.name}",
        )
    )
    recovery: dict[tuple[str, int], tuple[float, float, float]] = {}
    if spec.recovery is not None:
        source = f"{spec.source} (recovery)"
        base = load_yaml(spec.scenario_path(), what="scenario")
        labels = [
            e.label for e in parse_scenario(base, source=source, base_dir=Path(base_dir)).estimators
        ]
        rec_jobs = [
            ((label, seed), ({**base, "seed": seed}, base_dir, source, spec.recovery, label))
            for seed in spec.seed_list
            for label in labels
        ]
        recovery = dict(
            parallel_map(
                _run_recovery,
                rec_jobs,
                scheduler=scheduler,
                workers=workers,
                progress=progress,
                desc="recovery",
            )
        )
    rows = _table(points, results)
    n_workers = worker_count(workers, len(jobs)) if scheduler is None else None
    with atomic_output_dir(out, kind="robustness", where=where) as tmp:
        _write_table(tmp / "table.csv", rows)
        summary = summarise(spec, rows, recovery)
        figures = []
        for factor in spec.factors:
            name = f"factor_{factor.name}.png"
            factor_figure(tmp / name, factor, summary["factors"][factor.name])
            figures.append(name)
        if spec.presets:
            preset_figure(tmp / "presets.png", summary["presets"])
            figures.append("presets.png")
        if recovery:
            recovery_figure(tmp / "recovery.png", summary["recovery"], spec.recovery)
            figures.append("recovery.png")
        summary["figures"] = figures
        summary["runs"] = len(jobs)
        summary["wall_s"] = round(time.perf_counter() - t_start, 1)
        summary["workers"] = n_workers
        write_json(tmp / "summary.json", summary)
        (tmp / "robustness_section.md").write_text(readme_section(spec, summary, out.name))
    if progress:
        print(
            f"[robustness {spec.name}] {len(jobs)} runs in {summary['wall_s']:.1f} s wall "
            f"({n_workers} workers) -> {out}",
            file=sys.stderr,
        )
    return summary
