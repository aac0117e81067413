"""A study's tables: ``criteria.csv``, ``criteria.json``, ``README_section.md``, the text table.

Rows are in the order of the study file: every trace, and within a trace
every variant (the references, then each sweep's values).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mrisim.experiments.study.spec import StudySpec, short_number
from mrisim.experiments.study.traces import SimulatedTrace

__all__ = [
    "CRITERIA_COLUMNS",
    "write_criteria_csv",
    "json_safe",
    "format_criteria_table",
    "study_summary",
    "readme_section",
]

#: Columns of ``criteria.csv``, in order.
CRITERIA_COLUMNS = (
    "trace",
    "estimator",
    "param",
    "value",
    "crit1_mae_mm",
    "crit2_std_mm",
    "crit2_std_deg",
    "motion_rot_err_deg",
    "motion_trans_err_mm",
    "convergence_s",
    "step_median_ms",
)


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if math.isnan(v):
            return "nan"
        return f"{v:.6g}"
    return "" if v is None else v


def write_criteria_csv(path: Path, rows: Sequence[dict]) -> None:
    """``criteria.csv``: the :data:`CRITERIA_COLUMNS` of each row, numbers to 6 digits."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CRITERIA_COLUMNS)
    for row in rows:
        writer.writerow([_fmt(row[c]) for c in CRITERIA_COLUMNS])
    path.write_text(buf.getvalue())


def json_safe(obj: Any) -> Any:
    """Non-finite floats as None (strict JSON); everything else as is."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return json_safe(obj.item())
    return obj


def format_criteria_table(rows: Sequence[dict]) -> str:
    """The criteria as a fixed-width text table, one line per trace and variant."""
    head = (
        f"{'trace':<10} {'estimator':<9} {'value':>6} {'crit1 mm':>9} {'crit2 mm':>9} "
        f"{'crit2 deg':>9} {'mot. deg':>9} {'mot. mm':>8} {'conv. s':>8} {'step ms':>8}"
    )
    lines = [head]
    for r in rows:
        value = "" if r["value"] is None else short_number(r["value"])
        conv = r["convergence_s"]
        conv_text = "inf" if conv is None or math.isinf(conv) else f"{conv:.2f}"
        lines.append(
            f"{r['trace']:<10} {r['estimator']:<9} {value:>6} {r['crit1_mae_mm']:>9.4f} "
            f"{r['crit2_std_mm']:>9.4f} {r['crit2_std_deg']:>9.4f} "
            f"{r['motion_rot_err_deg']:>9.3f} {r['motion_trans_err_mm']:>8.3f} "
            f"{conv_text:>8} {r['step_median_ms']:>8.2f}"
        )
    return "\n".join(lines)


def study_summary(
    spec: StudySpec,
    traces: Sequence[SimulatedTrace],
    rows: Sequence[dict],
    figures: Sequence[str],
    *,
    wall_s: float,
    track_s: float,
    workers: int | None,
    scheduler: str | None,
) -> dict[str, Any]:
    """What ``criteria.json`` holds: the study, its traces, every row and the costs."""
    trace_info = {}
    for tr in traces:
        t = tr.t_s
        trace_info[tr.name] = {
            "description": tr.spec.description,
            "n_samples": int(t.size),
            "movements_s": [[float(t[a]), float(t[b - 1])] for a, b in tr.seg.movements],
            "mft_s": float(tr.seg.mft.sum() * spec.period_s),
            "n_mft_segments": len(tr.seg.mft_segments),
        }
    n_jobs = len(rows)
    return {
        "study": spec.name,
        "source": spec.source,
        "seed": spec.seed,
        "duration_s": spec.duration_s,
        "sample_period_ms": spec.period_ms,
        "latency_ms": spec.latency_s * 1e3,
        "criteria": spec.criteria.model_dump(),
        "columns": list(CRITERIA_COLUMNS),
        "notes": (
            "crit1_mae_mm: point rows only (mm); crit1_mae_vectors: orientation-vector rows. "
            "convergence_s: median over movements; null (inf in the CSV) = not converged "
            "before the next movement. Non-finite numbers are null in this file."
        ),
        "traces": trace_info,
        "rows": list(rows),
        "figures": list(figures),
        "wall_s": round(wall_s, 2),
        "tracking_wall_s": round(track_s, 2),
        "settings": n_jobs,
        "settings_per_s": n_jobs / max(wall_s, 1e-9),
        "workers": workers,
        "scheduler": scheduler,
    }


def readme_section(spec: StudySpec, summary: dict, folder: str) -> str:
    """``README_section.md``: what was run, the table and the figures, in Markdown."""
    lines = [
        "## Experiment 1: parameter sensitivity (the paper's Fig. 1)",
        "",
        f"`{spec.source}`: {len(spec.traces)} traces of {spec.duration_s:g} s, one tracker "
        f"sample per {spec.period_ms:g} ms, latency {summary['latency_ms']:g} ms; "
        f"the MFT starts {spec.criteria.settle_s:g} s after each movement "
        f"(warm-up {spec.criteria.warmup_s:g} s). Criterion 1: mean |B x_hat(t) - y(t)| "
        "over the MFT (point rows, mm); criterion 2: standard deviation of the estimates "
        "about their own mean per MFT segment (RMS over axes); motion errors against the "
        "truth while moving; convergence: median time after a movement until the estimate "
        f"stays within {spec.criteria.convergence_tol_mm:g} mm and "
        f"{spec.criteria.convergence_tol_deg:g} deg of the noise-free tracker's pose.",
        "",
    ]
    strided: dict[int, list[str]] = {}
    for r in summary["rows"]:
        if r["predict_every"] > 1 and r["estimator"] not in strided.get(r["predict_every"], []):
            strided.setdefault(r["predict_every"], []).append(r["estimator"])
    for every, labels in sorted(strided.items()):
        lines += [
            f"{', '.join(labels)}: predicted and scored at one sample in {every} "
            f"({every * spec.period_ms:g} ms apart; `predict_every`). The "
            "estimators get every sample; the criteria are estimated from a 1-in-"
            f"{every} sample of the time, the convergence time is resolved to "
            f"{every * spec.period_ms:g} ms and its moving average holds {every}x "
            "fewer estimates; a step is one prediction plus the updates since the previous one.",
            "",
        ]
    for name, info in summary["traces"].items():
        if info["description"]:
            lines.append(f"- `{name}`: {info['description']}")
    lines += ["", f"![trade-off]({folder}/tradeoff.png)", ""]
    lines += [
        "| trace | estimator | value | crit1 (mm) | crit2 (mm) | crit2 (deg) "
        "| motion rot. err (deg) | motion transl. err (mm) | convergence (s) | step (ms) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary["rows"]:
        value = "" if r["value"] is None else f"{r['param']}={short_number(r['value'])}"
        conv = r["convergence_s"]
        conv_text = "not converged" if conv is None or math.isinf(conv) else f"{conv:.2f}"
        lines.append(
            f"| {r['trace']} | {r['estimator']} | {value} | {r['crit1_mae_mm']:.4f} "
            f"| {r['crit2_std_mm']:.4f} | {r['crit2_std_deg']:.4f} "
            f"| {r['motion_rot_err_deg']:.3f} | {r['motion_trans_err_mm']:.3f} "
            f"| {conv_text} | {r['step_median_ms']:.2f} |"
        )
    lines += [""]
    lines += [f"![{p}]({folder}/{p})" for p in summary["figures"][1:]]
    where = (
        f"{summary['workers']} worker processes"
        if summary.get("scheduler") is None
        else f"on the dask.distributed cluster at {summary['scheduler']}"
    )
    lines += [
        "",
        f"Wall time {summary['wall_s']:.1f} s for {summary['settings']} settings "
        f"({summary['settings_per_s']:.3f} settings/s, {where}).",
    ]
    return "\n".join(lines) + "\n"
