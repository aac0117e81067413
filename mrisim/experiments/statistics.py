"""Summaries of repeated runs: means, 95% intervals and paired comparisons.

Used for the paper's Experiment 2 over noise seeds: each seed is one paired
observation of every estimator (the same noise realisation for all of them),
so differences between estimators are tested per seed (paired t-test, with
the Wilcoxon signed-rank test as a distribution-free check), Holm-corrected
over the pairs compared.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from itertools import combinations
from pathlib import Path

import numpy as np
from scipy import stats

__all__ = ["mean_ci", "paired_comparison", "summarise_seed_table"]


def mean_ci(values: np.ndarray, *, level: float = 0.95) -> dict[str, float]:
    """Mean and the Student-t confidence interval of the mean."""
    v = np.asarray(values, dtype=np.float64)
    mean = float(v.mean())
    if v.size < 2:
        return {"mean": mean, "ci_low": mean, "ci_high": mean, "n": int(v.size)}
    half = float(stats.t.ppf(0.5 + level / 2, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size))
    return {"mean": mean, "ci_low": mean - half, "ci_high": mean + half, "n": int(v.size)}


def paired_comparison(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    """Paired difference ``a - b``: mean, 95% interval, t-test and Wilcoxon p-values."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    out = {f"diff_{k}": v for k, v in mean_ci(d).items() if k != "n"}
    out["p_ttest"] = float(stats.ttest_rel(a, b).pvalue) if d.size > 1 else float("nan")
    nonzero = d[d != 0]
    out["p_wilcoxon"] = float(stats.wilcoxon(nonzero).pvalue) if nonzero.size > 5 else float("nan")
    return out


def _holm(p_values: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the input order."""
    order = np.argsort(p_values)
    m = len(p_values)
    adjusted = np.empty(m)
    running = 0.0
    for rank, idx in enumerate(order):
        running = max(running, (m - rank) * p_values[idx])
        adjusted[idx] = min(1.0, running)
    return adjusted.tolist()


def summarise_seed_table(
    path: str | Path,
    *,
    metric: str = "nrmse",
    estimators: list[str] | None = None,
    alpha: float = 0.05,
) -> dict:
    """Per-estimator mean and 95% interval of ``metric``, and paired comparisons.

    Parameters
    ----------
    path : path-like
        A sweep table with a ``seed`` column (one row per seed and estimator).
    metric : str
        Column to summarise.
    estimators : list of str, optional
        Which estimators to compare pairwise; default all but ``oracle``.
    alpha : float
        Significance level for the Holm-adjusted paired t-test.
    """
    by_est: dict[str, dict[str, float]] = defaultdict(dict)
    with Path(path).open(newline="") as f:
        for row in csv.DictReader(f):
            if not row.get("error"):  # failed points and estimators have no metrics
                by_est[row["estimator"]][row["seed"]] = float(row[metric])
    names = estimators or [n for n in by_est if n != "oracle"]
    seeds = sorted(set.intersection(*(set(by_est[n]) for n in names)), key=int)
    values = {n: np.array([by_est[n][s] for s in seeds]) for n in names}
    summary = {
        "metric": metric,
        "n_seeds": len(seeds),
        "estimators": {n: mean_ci(values[n]) for n in names},
    }
    pairs = list(combinations(names, 2))
    comparisons = [paired_comparison(values[a], values[b]) for a, b in pairs]
    adjusted = _holm([c["p_ttest"] for c in comparisons])
    summary["paired"] = {
        f"{a} - {b}": {**c, "p_holm": p, "significant": bool(p < alpha)}
        for (a, b), c, p in zip(pairs, comparisons, adjusted, strict=True)
    }
    return summary
