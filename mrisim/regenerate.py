"""``mrisim figures``: regenerate every image and table under ``results/``.

From ``scenarios/``:

- each scenario ``scenarios/*.yaml`` is run into ``results/NAME/``
  (``comparison.png``, ``poses.png``, ``metrics.json``; ``results.h5`` too,
  which is not committed);
- each sweep ``scenarios/sweeps/*.yaml`` is run afresh into its table; a sweep
  over ``seed`` is summarised next to it (``*_summary.json``: mean, 95%
  interval, paired tests);
- each tracking study ``scenarios/studies/*.yaml`` is run into its folder;
- ``results/README.md`` is written from what was produced, with the paper's
  numbers beside mrisim's, and the wall time of each stage.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from mrisim.report import summarise_seed_table

__all__ = ["regenerate", "PAPER_NRMSE"]

#: NRMSE reported by Erem et al. for their simulated Experiment 2.
PAPER_NRMSE = {"hankel": 0.08, "static": 0.10, "ukf": 0.13}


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
    from mrisim.cli import write_run
    from mrisim.scenario import load_scenario
    from mrisim.simulation import run_scenario
    from mrisim.study import load_study, run_study
    from mrisim.sweep import load_sweep, run_sweep

    timings: dict[str, float] = {}
    throughput: dict[str, float] = {}
    t_all = time.perf_counter()
    scenario_files = sorted(scenarios_dir.glob("*.yaml"))
    sweep_files = sorted((scenarios_dir / "sweeps").glob("*.yaml"))
    study_files = sorted((scenarios_dir / "studies").glob("*.yaml"))
    # Validate everything first, so that a bad file fails before hours of work.
    scenarios = [load_scenario(p) for p in scenario_files]
    sweeps = [load_sweep(p) for p in sweep_files]
    studies = [(p, load_study(p)) for p in study_files]

    for scenario in scenarios:
        t = time.perf_counter()
        run = run_scenario(scenario, progress=progress)
        write_run(run, results_dir / scenario.name)
        _stage(timings, f"scenario {scenario.name}", t)

    for spec in sweeps:
        t = time.perf_counter()
        table = spec.output_path()
        if table.exists():
            table.unlink()  # regenerate afresh; `mrisim sweep` itself resumes
        _, n_run, _ = run_sweep(spec, workers=workers, progress=progress)
        _stage(timings, f"sweep {spec.name}", t)
        throughput[spec.name] = n_run / max(timings[f"sweep {spec.name}"], 1e-9)
        if "seed" in spec.grid:
            summary = summarise_seed_table(table)
            summary_path = table.with_name(f"{table.stem}_summary.json")
            summary_path.write_text(json.dumps(summary, indent=2) + "\n")

    for path, study in studies:
        t = time.perf_counter()
        run_study(path, out_dir=results_dir / study.name, workers=workers, progress=progress)
        _stage(timings, f"study {study.name}", t)

    timings["total"] = round(time.perf_counter() - t_all, 1)
    write_results_readme(results_dir, timings, throughput)
    return timings


def _metrics_table(metrics: dict) -> list[str]:
    lines = [
        "| estimator | NRMSE | SSIM | rot. error mean / max (deg) | transl. error mean / max (mm) "
        "| step median / p95 (ms) |",
        "|---|---|---|---|---|---|",
    ]
    for name, m in metrics["estimators"].items():
        lines.append(
            f"| {name} | {m['nrmse']:.4f} | {m['ssim']:.4f} "
            f"| {m['rot_err_deg']['mean']:.3f} / {m['rot_err_deg']['max']:.3f} "
            f"| {m['trans_err_mm']['mean']:.3f} / {m['trans_err_mm']['max']:.3f} "
            f"| {m['step_ms']['median']:.3f} / {m['step_ms']['p95']:.3f} |"
        )
    return lines


def _seed_section(summary: dict) -> list[str]:
    lines = [
        f"Over {summary['n_seeds']} noise seeds (the motion is fixed; the seed changes the "
        "tracker noise), NRMSE mean and 95% interval, with the paper's figure:",
        "",
        "| estimator | mrisim mean | 95% interval | paper |",
        "|---|---|---|---|",
    ]
    for name, s in summary["estimators"].items():
        paper = PAPER_NRMSE.get(name)
        lines.append(
            f"| {name} | {s['mean']:.4f} | [{s['ci_low']:.4f}, {s['ci_high']:.4f}] "
            f"| {paper if paper is not None else '–'} |"
        )
    means = {n: s["mean"] for n, s in summary["estimators"].items()}
    ours = " < ".join(sorted(means, key=means.get))
    paper = " < ".join(sorted(PAPER_NRMSE, key=PAPER_NRMSE.get))
    lines += ["", f"Ordering by mean NRMSE: mrisim {ours}; the paper {paper}."]
    lines += [
        "",
        "Paired differences over seeds (paired t-test, Holm-adjusted over the pairs; "
        "Wilcoxon signed-rank as a check):",
        "",
        "| pair | mean difference | 95% interval | p (t) | p (Holm) | p (Wilcoxon) | significant |",
        "|---|---|---|---|---|---|---|",
    ]
    for pair, c in summary["paired"].items():
        lines.append(
            f"| {pair} | {c['diff_mean']:+.4f} | [{c['diff_ci_low']:+.4f}, "
            f"{c['diff_ci_high']:+.4f}] | {c['p_ttest']:.2g} | {c['p_holm']:.2g} "
            f"| {c['p_wilcoxon']:.2g} | {'yes' if c['significant'] else 'no'} |"
        )
    return lines


def write_results_readme(
    results_dir: Path, timings: dict[str, float], throughput: dict[str, float]
) -> None:
    """Write ``results/README.md`` from the files under ``results_dir``."""
    lines = [
        "# Results",
        "",
        "Everything here is regenerated from `scenarios/` by `mrisim figures` "
        "(`results.h5` files are written too but not committed).",
        "",
    ]
    fig2 = results_dir / "paper_fig2"
    if (fig2 / "metrics.json").exists():
        metrics = json.loads((fig2 / "metrics.json").read_text())
        lines += [
            "## Experiment 2: simulated prospective correction (the paper's Fig. 2)",
            "",
            "`scenarios/paper_fig2.yaml` (its header explains the trajectory). "
            "![comparison](paper_fig2/comparison.png)",
            "",
            "![poses](paper_fig2/poses.png)",
            "",
            f"Seed {metrics['seed']}:",
            "",
            *_metrics_table(metrics),
            "",
        ]
        summary_path = fig2 / "seeds_summary.json"
        if summary_path.exists():
            lines += [*_seed_section(json.loads(summary_path.read_text())), ""]
        lines += ["DISCUSSION_FIG2", ""]
    fig1 = results_dir / "paper_fig1"
    if (fig1 / "README_section.md").exists():
        lines += [(fig1 / "README_section.md").read_text().strip(), "", "DISCUSSION_FIG1", ""]
    for path in sorted(results_dir.glob("*/metrics.json")):
        if path.parent.name == "paper_fig2":
            continue
        metrics = json.loads(path.read_text())
        lines += [
            f"## Scenario `{metrics['scenario']}`",
            "",
            f"![comparison]({path.parent.name}/comparison.png)",
            "",
            *_metrics_table(metrics),
            "",
        ]
    lines += ["## Regeneration time", "", "| stage | wall time (s) |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in timings.items()]
    if throughput:
        lines += [
            "",
            "Sweep throughput: "
            + ", ".join(f"{k} {v:.3f} settings/s" for k, v in throughput.items())
            + " (local worker processes on this 2-core machine).",
        ]
    text = "\n".join(lines) + "\n"
    # Hand-written discussions (results/paper_figN_discussion.md) go under their experiment.
    for name in ("paper_fig2", "paper_fig1"):
        discussion = results_dir / f"{name}_discussion.md"
        body = discussion.read_text().strip() if discussion.exists() else ""
        text = text.replace(f"DISCUSSION_{name.upper().removeprefix('PAPER_')}\n", body + "\n")
    (results_dir / "README.md").write_text(text)
