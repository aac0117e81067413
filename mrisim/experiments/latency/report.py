"""The latency study's tables: the no-regret check, step-time ratios and the README section."""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "write_rows_csv",
    "no_regret",
    "cell_met",
    "step_ratios",
    "section_markdown",
    "TARGET_RATIO",
    "ABSOLUTE_TOLERANCE",
]

#: The no-regret criterion, stated once: a cell is met by an estimator within this factor
#: of the cell's best ...
TARGET_RATIO = 1.10

#: ... or within this much of it (deg for rotation, mm for translation), so that
#: sub-micrometre differences on a still head do not count.
ABSOLUTE_TOLERANCE = {"rotation": 0.005, "translation": 0.005}

_METRICS = {"rotation": "rot_err_mean_deg", "translation": "trans_err_mean_mm"}


def write_rows_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """Rows (dicts with the same keys) as CSV; mappings are written as JSON."""
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {k: json.dumps(v) if isinstance(v, dict) else v for k, v in row.items()}
            )


def _finite_or_inf(value: float) -> float:
    """``value``, or inf where it is not finite (an estimator that failed a cell)."""
    return value if np.isfinite(value) else float("inf")


def _least(values: dict[str, float]) -> float:
    """The least finite error of a cell (inf if none is finite)."""
    return min(_finite_or_inf(v) for v in values.values())


def _ratio(value: float, best: float) -> float:
    """Error over the cell's best: 1 where both are zero, inf where ``value`` is not finite."""
    value = _finite_or_inf(value)
    if best <= 0.0:
        return 1.0 if value <= 0.0 else float("inf")
    return value / best


def cell_met(value: float, best: float, metric: str) -> bool:
    """The no-regret criterion: within :data:`TARGET_RATIO` of ``best`` or
    :data:`ABSOLUTE_TOLERANCE` of it (a non-finite value never meets it)."""
    value = _finite_or_inf(value)
    return value <= TARGET_RATIO * best or value - best <= ABSOLUTE_TOLERANCE[metric]


def no_regret(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Each estimator's worst ratio to the best over the evaluation cells, its misses and wins.

    A cell is one (tracker, trace, latency, metric) outside the tuning
    recording; the ratio is the estimator's mean error over the least mean
    error of any estimator in that cell. A cell is missed where the estimator
    fails :func:`cell_met`; an estimator that misses none meets the target.
    """
    cells: dict[tuple, dict[str, float]] = defaultdict(dict)
    for r in rows:
        if r["role"] == "tuning":
            continue
        for metric, col in _METRICS.items():
            key = (r["tracker"], r["trace"], r["latency_spokes"], metric)
            cells[key][r["estimator"]] = float(r[col])
    estimators = sorted({e for c in cells.values() for e in c})
    worst: dict[str, dict[str, Any]] = {}
    wins: dict[str, list[str]] = {e: [] for e in estimators}
    missed: dict[str, int] = {e: 0 for e in estimators}
    for key, values in cells.items():
        best = _least(values)
        winner = min(values, key=lambda e: _finite_or_inf(values[e]))
        wins[winner].append("/".join(str(k) for k in key))
        for e, v in values.items():
            missed[e] += not cell_met(v, best, key[3])
            ratio = _ratio(v, best)
            if e not in worst or ratio > worst[e]["ratio"]:
                worst[e] = {"ratio": ratio, "cell": "/".join(str(k) for k in key)}
    by_metric = {
        e: {
            m: float(max(_ratio(v[e], _least(v)) for k, v in cells.items() if k[3] == m and e in v))
            for m in _METRICS
        }
        for e in estimators
    }
    met = [e for e in estimators if missed[e] == 0]
    best_compromise = min(estimators, key=lambda e: (missed[e], worst[e]["ratio"]))
    return {
        "target_ratio": TARGET_RATIO,
        "absolute_tolerance": ABSOLUTE_TOLERANCE,
        "missed": missed,
        "cells": len(cells),
        "worst": worst,
        "worst_by_metric": by_metric,
        "wins": {e: len(w) for e, w in wins.items()},
        "win_cells": wins,
        "meets_target": met,
        "best_compromise": best_compromise,
    }


def step_ratios(rows: list[dict[str, Any]], *, tracker: str) -> dict[str, dict[str, float]]:
    """Median step (update + predict) per estimator on ``tracker``, and its ratio to the UKF's."""
    steps: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        if r["tracker"] == tracker and r["latency_spokes"] == rows[0]["latency_spokes"]:
            steps[r["estimator"]].append(float(r["update_ms"]) + float(r["predict_ms"]))
    med = {e: float(np.median(v)) for e, v in steps.items()}
    # the estimator labelled ukf, else the first whose label starts so
    ukf = med.get("ukf", next((med[e] for e in med if e.startswith("ukf")), float("nan")))
    return {e: {"step_ms": m, "ratio_to_ukf": m / ukf} for e, m in med.items()}


def _table(rows: list[dict[str, Any]], tracker: str, trace: str, estimators: list[str]) -> str:
    lines = [
        "| latency (spokes, ms) | " + " | ".join(estimators) + " |",
        "|---|" + "---|" * len(estimators),
    ]
    sel = [r for r in rows if r["tracker"] == tracker and r["trace"] == trace]
    for lat in sorted({r["latency_spokes"] for r in sel}):
        at = {r["estimator"]: r for r in sel if r["latency_spokes"] == lat}
        rot = {e: at[e]["rot_err_mean_deg"] for e in estimators}
        tr = {e: at[e]["trans_err_mean_mm"] for e in estimators}
        cells = []
        for e in estimators:
            r_txt = f"{rot[e]:.4f}"
            t_txt = f"{tr[e]:.4f}"
            if rot[e] == min(rot.values()):
                r_txt = f"**{r_txt}**"
            if tr[e] == min(tr.values()):
                t_txt = f"**{t_txt}**"
            cells.append(f"{r_txt} / {t_txt}")
        ms = at[estimators[0]]["latency_ms"]
        lines.append(f"| {lat} ({ms:g} ms) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def section_markdown(spec: Any, rows: list[dict[str, Any]], summary: dict, folder: str) -> str:
    """The study's section of results/README.md."""
    estimators = list(dict.fromkeys(r["estimator"] for r in rows))
    out = [
        f"## Latency study ({spec.name})",
        "",
        f"Pose error against prediction horizon: latencies {spec.latencies_spokes} spokes at "
        f"TR {spec.spoke_ms:g} ms, trackers "
        + ", ".join(f"{k} ({v:g} ms)" for k, v in summary["trackers"].items())
        + f". Every parameter tuned on `{spec.tune_on}` ({summary['tune_tracker']}), evaluated "
        "on the others. Cells: mean rotation error (deg) / mean translation error (mm); the "
        "least of each in bold. Wall time "
        f"{summary['wall_s']:.0f} s.",
        "",
        "Chosen parameters: "
        + "; ".join(
            f"`{e}` {json.dumps(p) if p else '(none tuned)'}"
            for e, p in summary["chosen_params"].items()
        ),
        "",
    ]
    for tracker in summary["trackers"]:
        out.append(f"![latency, {tracker}]({folder}/latency_{tracker}.png)")
        out.append("")
        for trace in dict.fromkeys(r["trace"] for r in rows):
            role = next(r["role"] for r in rows if r["trace"] == trace)
            out += [
                f"**{trace}** ({role}, {tracker})",
                "",
                _table(rows, tracker, trace, estimators),
                "",
            ]
    reg = summary["no_regret"]
    tol = reg["absolute_tolerance"]
    out += [
        f"No-regret check over {reg['cells']} evaluation cells (a cell is met within "
        f"{(reg['target_ratio'] - 1) * 100:.0f}% of its best or within "
        f"{tol['rotation']:g} deg / {tol['translation']:g} mm of it):",
        "",
        "| estimator | cells missed | worst ratio | worst rotation | worst translation | where "
        "| cells won |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in estimators:
        w = reg["worst"][e]
        m = reg["worst_by_metric"][e]
        out.append(
            f"| {e} | {reg['missed'][e]} | {w['ratio']:.3f} | {m['rotation']:.3f} | "
            f"{m['translation']:.3f} | {w['cell']} | {reg['wins'][e]} |"
        )
    met = reg["meets_target"]
    out += [
        "",
        ("Meets the target: " + ", ".join(met)) if met else "No estimator meets the target.",
        f" Best compromise (fewest cells missed, then least worst ratio): "
        f"`{reg['best_compromise']}`.",
        "",
        "Step time (update + predict, median) relative to the UKF in the same run:",
        "",
        "| estimator | step (ms) | ratio to ukf |",
        "|---|---|---|",
    ]
    for e, v in summary["step_ratios_to_ukf"].items():
        out.append(f"| {e} | {v['step_ms']:.3f} | {v['ratio_to_ukf']:.2f} |")
    if summary["imaging"]:
        lats = sorted({r["latency_spokes"] for r in summary["imaging"]})
        labels = list(dict.fromkeys(r["estimator"] for r in summary["imaging"]))
        out += ["", "Prospective NRMSE of the imaging scenario:", ""]
        out.append("| estimator | " + " | ".join(f"{lat} spokes" for lat in lats) + " |")
        out.append("|---|" + "---|" * len(lats))
        for e in labels:
            vals = {
                r["latency_spokes"]: r["nrmse"] for r in summary["imaging"] if r["estimator"] == e
            }
            out.append(f"| {e} | " + " | ".join(f"{vals[lat]:.4f}" for lat in lats) + " |")
    return "\n".join(out) + "\n"
