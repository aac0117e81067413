"""A robustness study's figures: each factor's curves, the presets' bars, the recovery times.

Drawn on :class:`matplotlib.figure.Figure` objects and saved directly, never
through pyplot's global state (as :mod:`mrisim.run.figures`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from mrisim.experiments.robustness.report import METRICS

__all__ = ["factor_figure", "preset_figure", "recovery_figure"]

_TITLES = {
    "rot_err_mean_deg": "mean rotation error (deg)",
    "trans_err_mean_mm": "mean translation error (mm)",
    "nrmse": "NRMSE",
}


def _colours(labels) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {lb: cmap(i % 10) for i, lb in enumerate(labels)}


def factor_figure(path: str | Path, factor, summary: dict[str, Any]) -> None:
    """Three panels (rotation, translation, NRMSE) against the factor, one line per estimator.

    Error bars: the 95% intervals over seeds. ``none`` is left out (its
    errors are the motion itself and would flatten every other curve).
    """
    labels = [lb for lb in summary["estimators"] if lb != "none"]
    colours = _colours(labels)
    x = np.array(summary["x"])
    fig = Figure(figsize=(13, 3.8), layout="constrained")
    for ax, metric in zip(fig.subplots(1, 3), METRICS, strict=True):
        for lb in labels:
            s = summary["estimators"][lb][metric]
            mean = np.array(s["mean"])
            err = np.vstack([mean - np.array(s["ci_low"]), np.array(s["ci_high"]) - mean])
            style = "--" if lb.endswith("_robust") else "-"
            ax.errorbar(
                x,
                mean,
                yerr=err,
                label=lb,
                color=colours[lb],
                ls=style,
                marker="o",
                ms=3,
                capsize=2,
                lw=1.2,
            )
        ax.set_xticks(x, [f"{v:.3g}" for v in x])
        ax.set_xlabel(summary["label"])
        ax.set_title(_TITLES[metric], fontsize=10)
        ax.grid(alpha=0.3)
    fig.axes[0].legend(fontsize=7, ncol=2)
    fig.suptitle(f"{factor.name}: {summary['key']}", fontsize=11)
    fig.savefig(path, dpi=110)


def preset_figure(path: str | Path, presets: dict[str, Any]) -> None:
    """Grouped bars: each estimator's mean rotation error and NRMSE with each preset."""
    names = list(presets)
    labels = [lb for lb in next(iter(presets.values()))["estimators"] if lb != "none"]
    colours = _colours(labels)
    width = 0.8 / max(len(labels), 1)
    fig = Figure(figsize=(12, 4), layout="constrained")
    for ax, metric in zip(fig.subplots(1, 2), ("rot_err_mean_deg", "nrmse"), strict=True):
        for i, lb in enumerate(labels):
            means = [presets[n]["estimators"][lb][metric]["mean"] for n in names]
            lo = [presets[n]["estimators"][lb][metric]["ci_low"] for n in names]
            hi = [presets[n]["estimators"][lb][metric]["ci_high"] for n in names]
            pos = np.arange(len(names)) + (i - (len(labels) - 1) / 2) * width
            err = np.vstack([np.array(means) - lo, np.array(hi) - means])
            ax.bar(pos, means, width, yerr=err, label=lb, color=colours[lb], capsize=2)
        ax.set_xticks(np.arange(len(names)), names)
        ax.set_yscale("log")
        ax.set_title(_TITLES[metric], fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    fig.axes[0].legend(fontsize=7, ncol=2)
    fig.suptitle("tracker presets (log scale; bars: 95% intervals over seeds)", fontsize=11)
    fig.savefig(path, dpi=110)


def recovery_figure(path: str | Path, recovery: dict[str, Any], spec) -> None:
    """Each estimator's mean and largest recovery time after the occlusion burst."""
    labels = [lb for lb in recovery if lb != "none"]
    mean = [recovery[lb]["recovery_s_mean"] or 0.0 for lb in labels]
    top = [recovery[lb]["recovery_s_max"] or 0.0 for lb in labels]
    fig = Figure(figsize=(7, 3.5), layout="constrained")
    ax = fig.subplots()
    pos = np.arange(len(labels))
    ax.bar(pos - 0.2, np.array(mean) * 1e3, 0.4, label="mean over seeds")
    ax.bar(pos + 0.2, np.array(top) * 1e3, 0.4, label="largest")
    ax.set_xticks(pos, labels, rotation=30, ha="right")
    ax.set_ylabel("recovery time (ms)")
    ax.set_title(f"after a {spec.burst_s * 1e3:.0f} ms occlusion of a still head", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.savefig(path, dpi=110)
