"""The latency study's figure: pose error against latency, one row per trace."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

__all__ = ["latency_figure"]


def latency_figure(path: Path, spec: Any, rows: list[dict[str, Any]], tracker: str) -> None:
    """Mean rotation and translation error against latency (ms), every estimator, every trace."""
    sel = [r for r in rows if r["tracker"] == tracker]
    traces = list(dict.fromkeys(r["trace"] for r in sel))
    estimators = list(dict.fromkeys(r["estimator"] for r in sel))
    fig = Figure(figsize=(9.0, 2.3 * len(traces) + 0.6), layout="constrained")
    axes = fig.subplots(len(traces), 2, squeeze=False)
    for i, trace in enumerate(traces):
        role = next(r["role"] for r in sel if r["trace"] == trace)
        for j, (col, unit) in enumerate(
            [
                ("rot_err_mean_deg", "rotation error (deg)"),
                ("trans_err_mean_mm", "translation error (mm)"),
            ]
        ):
            ax = axes[i, j]
            for e in estimators:
                pts = sorted(
                    (r["latency_ms"], r[col])
                    for r in sel
                    if r["trace"] == trace and r["estimator"] == e
                )
                style = "--" if e.endswith("_paper") else "-"
                ax.plot([p[0] for p in pts], [p[1] for p in pts], style, marker="o", ms=3, label=e)
            ax.set_title(f"{trace} ({role})", fontsize=9)
            ax.set_ylabel(unit, fontsize=8)
            ax.set_yscale("log")
            ax.tick_params(labelsize=7)
            if i == len(traces) - 1:
                ax.set_xlabel("latency (ms)", fontsize=8)
    axes[0, 1].legend(fontsize=7, ncol=2)
    fig.suptitle(f"Pose error against latency, tracker {tracker} (TR {spec.spoke_ms:g} ms)")
    fig.savefig(path, dpi=110)
