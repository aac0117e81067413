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
  numbers beside mrisim's, and the wall time of each stage.
"""

from __future__ import annotations

import time
from pathlib import Path

from mrisim.experiments.latency import load_latency, run_latency
from mrisim.experiments.robustness import load_robustness, run_robustness
from mrisim.experiments.statistics import summarise_seed_table
from mrisim.experiments.study import load_study, run_study
from mrisim.experiments.sweep import load_sweep, run_sweep
from mrisim.output import check_output_dir, check_output_file, record_file, run_output_dir
from mrisim.reproduce.readme import check_report_writable, write_results_readme
from mrisim.run.builder import check_scenario, load_scenario, run_scenario
from mrisim.run.folder import write_json, write_run

__all__ = ["regenerate"]


def _stage(timings: dict[str, float], name: str, start: float) -> None:
    timings[name] = round(time.perf_counter() - start, 1)
    print(f"[figures] {name}: {timings[name]:.1f} s", flush=True)


def regenerate(
    scenarios_dir: Path = Path("scenarios"),
    results_dir: Path = Path("results"),
    *,
    workers: int | None = None,
    progress: bool = True,
) -> dict[str, float]:
    """Run every scenario, sweep and study; write ``results/README.md``.

    Returns
    -------
    dict
        Wall time (s) of each stage and in total.
    """
    timings: dict[str, float] = {}
    throughput: dict[str, float] = {}
    seed_summaries: dict[str, Path] = {}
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

    for scenario in scenarios:
        t = time.perf_counter()
        run = run_scenario(scenario, progress=progress)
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
            write_json(summary_path, summarise_seed_table(table))
            record_file(summary_path)
            base = load_scenario((spec.base_dir or Path.cwd()) / spec.scenario)
            seed_summaries[base.name] = summary_path

    for kind, run_kind, files in file_stages:
        for path, spec in files:
            t = time.perf_counter()
            out = run_output_dir(spec.name, results_dir=results_dir)
            run_kind(path, out_dir=out, workers=workers, progress=progress)
            _stage(timings, f"{kind} {spec.name}", t)

    timings["total"] = round(time.perf_counter() - t_all, 1)
    write_results_readme(results_dir, timings, throughput, seed_summaries)
    return timings
