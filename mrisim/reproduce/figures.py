"""``mrisim figures``: regenerate every image and table under ``results/``.

From ``scenarios/``:

- each scenario ``scenarios/*.yaml`` is run into ``results/NAME/``
  (``comparison.png``, ``poses.png``, ``metrics.json``; ``results.h5`` too,
  which is not committed);
- each sweep ``scenarios/sweeps/*.yaml`` is run afresh into its table; a sweep
  over ``seed`` is summarised next to it (``*_summary.json``: mean, 95%
  interval, paired tests);
- each tracking study ``scenarios/studies/*.yaml`` is run into its folder;
- each robustness study ``scenarios/robustness/*.yaml`` is run into its folder;
- each latency study ``scenarios/latency/*.yaml`` is run into its folder;
- ``results/README.md`` is written from what was produced, with the paper's
  numbers beside mrisim's, and the wall time of each stage (kept in
  ``results/regeneration.json`` with the date it was run).

``only`` (``mrisim figures --only NAME ...``) reruns just the named stages
(scenario, sweep or study names); the others' results stay, the README is
rewritten from every folder and shows each stage's time with the date of the
run that produced it.
"""

from __future__ import annotations

import datetime
import json
import time
from collections.abc import Sequence
from pathlib import Path

from mrisim.errors import MrisimInputError
from mrisim.experiments.latency import load_latency, run_latency
from mrisim.experiments.robustness import load_robustness, run_robustness
from mrisim.experiments.statistics import summarise_seed_table
from mrisim.experiments.study import load_study, run_study
from mrisim.experiments.sweep import load_sweep, run_sweep
from mrisim.output import (
    check_output_dir,
    check_output_file,
    is_mrisim_file,
    record_file,
    run_output_dir,
)
from mrisim.reproduce.readme import check_report_writable, write_results_readme
from mrisim.run.builder import check_scenario, load_scenario, run_scenario, run_workers
from mrisim.run.folder import write_json, write_run

__all__ = ["regenerate", "TIMINGS_FILE"]

#: The stage times of the runs that produced results/ (name -> wall_s, date).
TIMINGS_FILE = "regeneration.json"


def _stage(timings: dict[str, float], name: str, start: float) -> None:
    timings[name] = round(time.perf_counter() - start, 1)
    print(f"[figures] {name}: {timings[name]:.1f} s", flush=True)


def _chosen(names: list[str], only: Sequence[str] | None) -> set[str]:
    """The stage names to rerun: all, or ``only`` (each must name a stage)."""
    if only is None:
        return set(names)
    unknown = [n for n in only if n not in names]
    if unknown:
        raise MrisimInputError(
            f"mrisim figures --only: no stage named {', '.join(map(repr, unknown))}; "
            f"the stages are {', '.join(names)}"
        )
    return set(only)


def _earlier_timings(path: Path) -> dict[str, dict]:
    """The stage times recorded by earlier regenerations (none if mrisim did not write it)."""
    if not path.is_file() or not is_mrisim_file(path):
        return {}
    try:
        stages = json.loads(path.read_text(encoding="utf-8")).get("stages", {})
    except (OSError, ValueError, AttributeError):
        return {}
    return stages if isinstance(stages, dict) else {}


def regenerate(
    scenarios_dir: Path = Path("scenarios"),
    results_dir: Path = Path("results"),
    *,
    workers: int | None = None,
    progress: bool = True,
    only: Sequence[str] | None = None,
) -> dict[str, float]:
    """Run every scenario, sweep and study (or those named by ``only``); write the README.

    Returns
    -------
    dict
        Wall time (s) of each stage and in total.
    """
    timings: dict[str, float] = {}
    throughput: dict[str, float] = {}
    t_all = time.perf_counter()
    scenario_files = sorted(scenarios_dir.glob("*.yaml"))
    sweep_files = sorted((scenarios_dir / "sweeps").glob("*.yaml"))
    study_files = sorted((scenarios_dir / "studies").glob("*.yaml"))
    robustness_files = sorted((scenarios_dir / "robustness").glob("*.yaml"))
    # Validate everything first, so that a bad file fails before hours of work.
    scenarios = [load_scenario(p) for p in scenario_files]
    sweeps = [load_sweep(p) for p in sweep_files]
    studies = [(p, load_study(p)) for p in study_files]
    robustness = [(p, load_robustness(p)) for p in robustness_files]
    latency_files = sorted((scenarios_dir / "latency").glob("*.yaml"))
    latency = [(p, load_latency(p)) for p in latency_files]
    names = [
        *(sc.name for sc in scenarios),
        *(sw.name for sw in sweeps),
        *(spec.name for _, spec in [*studies, *robustness, *latency]),
    ]
    chosen = _chosen(names, only)
    seed_summaries = _seed_summaries(sweeps)
    scenarios = [sc for sc in scenarios if sc.name in chosen]
    sweeps = [sw for sw in sweeps if sw.name in chosen]
    studies, robustness, latency = (
        [(p, spec) for p, spec in files if spec.name in chosen]
        for files in (studies, robustness, latency)
    )
    for scenario in scenarios:  # ... and that every output may be written
        out = check_output_dir(
            run_output_dir(scenario.name, results_dir=results_dir),
            where=f"{scenario.source}: output",
        )
        check_scenario(scenario, output_dir=out)
    file_stages = [
        ("study", run_study, studies),
        ("robustness", run_robustness, robustness),
        ("latency", run_latency, latency),
    ]
    for _, _, files in file_stages:
        for _, spec in files:
            out = run_output_dir(spec.name, results_dir=results_dir)
            check_output_dir(out, where=f"{spec.source}: output")
    for spec in sweeps:
        check_output_file(
            spec.output_path(),
            where=f"sweep {spec.name}: output",
            suffixes=(".csv",),
            make_folder=True,
        )
    check_report_writable(results_dir)
    timings_path = check_output_file(
        results_dir / TIMINGS_FILE, where="mrisim figures", suffixes=(".json",), make_folder=True
    )

    for scenario in scenarios:
        t = time.perf_counter()
        run = run_scenario(scenario, progress=progress, workers=run_workers(scenario, workers))
        write_run(run, run_output_dir(scenario.name, results_dir=results_dir))
        _stage(timings, f"scenario {scenario.name}", t)

    for spec in sweeps:
        t = time.perf_counter()
        # afresh: every point rerun (`mrisim sweep` itself resumes)
        outcome = run_sweep(spec, fresh=True, workers=workers, progress=progress)
        table = outcome.path
        _stage(timings, f"sweep {spec.name}", t)
        throughput[spec.name] = outcome.n_run / max(timings[f"sweep {spec.name}"], 1e-9)
        if "seed" in spec.grid:
            summary_path = table.with_name(f"{table.stem}_summary.json")
            record_file(summary_path)
            write_json(summary_path, summarise_seed_table(table))

    for kind, run_kind, files in file_stages:
        for path, spec in files:
            t = time.perf_counter()
            out = run_output_dir(spec.name, results_dir=results_dir)
            run_kind(path, out_dir=out, workers=workers, progress=progress)
            _stage(timings, f"{kind} {spec.name}", t)

    timings["total"] = round(time.perf_counter() - t_all, 1)
    stages = _stage_record(timings, _earlier_timings(timings_path), names, full=only is None)
    record_file(timings_path)
    write_json(timings_path, {"stages": stages, "throughput_settings_per_s": throughput})
    write_results_readme(results_dir, stages, throughput, seed_summaries)
    return timings


def _seed_summaries(sweeps: list) -> dict[str, Path]:
    """Each sweep over seeds: its base scenario's name -> where its summary is written."""
    out = {}
    # a sweep over the seed alone speaks for its scenario before one that changes more
    for spec in sorted(sweeps, key=lambda sw: set(sw.grid) != {"seed"}):
        if "seed" in spec.grid:
            table = spec.output_path()
            base = load_scenario((spec.base_dir or Path.cwd()) / spec.scenario)
            out.setdefault(base.name, table.with_name(f"{table.stem}_summary.json"))
    return out


def _stage_record(
    timings: dict[str, float], earlier: dict[str, dict], names: list[str], *, full: bool
) -> dict[str, dict]:
    """Every stage's wall time and date: this run's, and the earlier ones kept by ``--only``."""
    today = datetime.date.today().isoformat()
    kinds = ("scenario", "sweep", "study", "robustness", "latency")
    current = {f"{k} {n}" for k in kinds for n in names}
    stages = {} if full else {k: v for k, v in earlier.items() if k in current}
    for key, wall_s in timings.items():
        if key != "total":
            stages[key] = {"wall_s": wall_s, "date": today}
    label = "total" if full else "total of the stages rerun (--only)"
    stages[label] = {"wall_s": timings["total"], "date": today}
    return stages
