"""A robustness study's summary (means and intervals over seeds, targets, rankings) and its
README section.

Every figure is a mean over the study's seeds with its 95% Student-t interval
(:func:`mrisim.experiments.statistics.mean_ci`). A target is met when every listed
estimator's mean rotation and translation errors at the target's value are at
most ``ratio`` times its own at the factor's first (clean) value. The paper's
ranking is that of Erem et al.'s Experiment 2 by NRMSE (``PAPER_NRMSE``:
hankel < static < ukf); it holds where the three estimators' mean NRMSEs come
in that order.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from typing import Any

import numpy as np

from mrisim.experiments.robustness.spec import RobustnessSpec, factor_x
from mrisim.experiments.statistics import mean_ci
from mrisim.run.metrics import PAPER_NRMSE

__all__ = ["METRICS", "PAPER_ORDER", "summarise", "readme_section"]

#: The scores summarised, with their units for the tables.
METRICS = {"rot_err_mean_deg": "deg", "trans_err_mean_mm": "mm", "nrmse": ""}
#: The paper's ranking by NRMSE, best first.
PAPER_ORDER = tuple(sorted(PAPER_NRMSE, key=PAPER_NRMSE.get))


def _stats(values: list[float]) -> dict[str, float]:
    return {k: v for k, v in mean_ci(np.array(values)).items() if k != "n"}


def _by(rows, *keys):
    out: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        out[tuple(row[k] for k in keys)].append(row)
    return out


def _order(means: dict[str, float], labels) -> list[str]:
    present = [lb for lb in labels if lb in means and math.isfinite(means[lb])]
    return sorted(present, key=lambda lb: means[lb])


def _ranking(estimators: dict[str, dict[str, dict[str, float]]]) -> dict[str, Any]:
    """Estimators ordered by each metric's mean (``none`` and ``oracle`` left out)."""
    judged = [lb for lb in estimators if lb not in ("none", "oracle")]
    out: dict[str, Any] = {
        m: _order({lb: estimators[lb][m]["mean"] for lb in judged}, judged) for m in METRICS
    }
    paper = _order({lb: estimators[lb]["nrmse"]["mean"] for lb in judged}, PAPER_ORDER)
    out["paper_order"] = paper
    out["paper_holds"] = paper == list(PAPER_ORDER) if len(paper) == len(PAPER_ORDER) else None
    return out


def _factor_summary(factor, rows) -> dict[str, Any]:
    by_value = _by(rows, "estimator")
    values = list(factor.values)
    labels = list(dict.fromkeys(r["estimator"] for r in rows))
    estimators: dict[str, dict] = {}
    for lb in labels:
        per_value: dict[str, list[dict]] = defaultdict(list)
        for r in by_value[(lb,)]:
            per_value[json.dumps(r["value"])].append(r)
        estimators[lb] = {}
        for m in METRICS:
            stats = [_stats([r[m] for r in per_value[json.dumps(v)]]) for v in values]
            estimators[lb][m] = {k: [s[k] for s in stats] for k in ("mean", "ci_low", "ci_high")}
    rankings = []
    for j in range(len(values)):
        at = {lb: {m: {"mean": estimators[lb][m]["mean"][j]} for m in METRICS} for lb in labels}
        rankings.append(_ranking(at))
    return {
        "key": factor.key,
        "label": factor.axis_label,
        "values": values,
        "x": [factor_x(v) for v in values],
        "estimators": estimators,
        "rankings": rankings,
    }


def _target_summary(spec: RobustnessSpec, factors: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    for t in spec.targets:
        f = factors[t.factor]
        j = f["values"].index(t.value)
        checked = {}
        for lb in t.estimators:
            est = f["estimators"].get(lb)
            if est is None:
                checked[lb] = {"missing": True, "pass": False}
                continue
            rot = est["rot_err_mean_deg"]["mean"][j] / est["rot_err_mean_deg"]["mean"][0]
            trans = est["trans_err_mean_mm"]["mean"][j] / est["trans_err_mean_mm"]["mean"][0]
            checked[lb] = {
                "rot_ratio": rot,
                "trans_ratio": trans,
                "pass": bool(rot <= t.ratio and trans <= t.ratio),
            }
        out.append(
            {
                "name": t.name,
                "factor": t.factor,
                "value": t.value,
                "ratio": t.ratio,
                "estimators": checked,
                "pass": all(c["pass"] for c in checked.values()),
            }
        )
    return out


def _recovery_summary(recovery: dict[tuple[str, int], tuple[float, float, float]]) -> dict:
    by_label: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
    for (label, _seed), figures in recovery.items():
        by_label[label].append(figures)
    out = {}
    for label, runs in by_label.items():
        times = np.array([r[0] for r in runs])
        finite = times[np.isfinite(times)]
        out[label] = {
            "recovery_s_mean": float(finite.mean()) if finite.size else None,
            "recovery_s_max": float(finite.max()) if finite.size else None,
            "never": int((~np.isfinite(times)).sum()),
            "before_deg": float(np.mean([r[1] for r in runs])),
            "after_deg": float(np.mean([r[2] for r in runs])),
        }
    return out


def summarise(
    spec: RobustnessSpec,
    rows: list[dict[str, Any]],
    recovery: dict[tuple[str, int], tuple[float, float, float]],
) -> dict[str, Any]:
    """The study's ``summary.json``: factors, presets, targets, recovery."""
    groups = _by(rows, "group")
    factors = {f.name: _factor_summary(f, groups[(f.name,)]) for f in spec.factors}
    presets = {}
    for name in spec.presets:
        preset_rows = [r for r in groups[("preset",)] if r["key"] == name]
        per_est = _by(preset_rows, "estimator")
        estimators = {
            lb: {m: _stats([r[m] for r in rs]) for m in METRICS} for (lb,), rs in per_est.items()
        }
        presets[name] = {"estimators": estimators, "ranking": _ranking(estimators)}
    return {
        "name": spec.name,
        "seeds": spec.seed_list,
        "metrics": list(METRICS),
        "paper_order": list(PAPER_ORDER),
        "factors": factors,
        "presets": presets,
        "targets": _target_summary(spec, factors),
        "recovery": _recovery_summary(recovery),
    }


# --------------------------------------------------------------------------- markdown


def _cell(est: dict, j: int) -> str:
    rot = est["rot_err_mean_deg"]["mean"][j]
    trans = est["trans_err_mean_mm"]["mean"][j]
    return f"{rot:.3f} / {trans:.3f} / {est['nrmse']['mean'][j]:.4f}"


def _value_text(v: Any) -> str:
    if isinstance(v, list | tuple):
        return "[" + ", ".join(f"{float(x):g}" for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def _factor_lines(name: str, f: dict, folder: str) -> list[str]:
    head = "| estimator | " + " | ".join(_value_text(v) for v in f["values"]) + " |"
    lines = [
        f"### {name}: `{f['key']}` ({f['label']})",
        "",
        f"![{name}]({folder}/factor_{name}.png)",
        "",
        "Mean rotation error (deg) / translation error (mm) / NRMSE at each value:",
        "",
        head,
        "|---" * (len(f["values"]) + 1) + "|",
    ]
    for lb, est in f["estimators"].items():
        cells = " | ".join(_cell(est, j) for j in range(len(f["values"])))
        lines.append(f"| {lb} | {cells} |")
    holds = [r["paper_holds"] for r in f["rankings"]]
    orders = [" < ".join(r["paper_order"]) for r in f["rankings"]]
    lines += [
        "",
        "The paper's ranking by NRMSE ("
        + " < ".join(PAPER_ORDER)
        + "): "
        + "; ".join(
            f"{_value_text(v)}: {'holds' if h else 'flips'} ({o})"
            for v, h, o in zip(f["values"], holds, orders, strict=True)
        )
        + ".",
        "",
    ]
    return lines


def readme_section(spec: RobustnessSpec, summary: dict[str, Any], folder: str) -> str:
    """The study's section of ``results/README.md``, written from its summary."""
    lines = [
        f"## Robustness study `{spec.name}`",
        "",
        f"The base scenario `{spec.scenario}` run for every value of every factor and every "
        f"tracker preset, over {len(summary['seeds'])} seeds (the same seeds everywhere: the "
        "tracker draws its faults after its white noise, so each seed's noise is the same at "
        f"every value); means over the seeds. {summary['runs']} runs in "
        f"{summary['wall_s']:.0f} s. Table `{folder}/table.csv`, summary "
        f"`{folder}/summary.json`.",
        "",
    ]
    if summary["targets"]:
        lines += [
            "### Targets",
            "",
            "| target | factor = value | allowed | estimator: rotation, translation ratio | met |",
            "|---|---|---|---|---|",
        ]
        for t in summary["targets"]:
            ratios = ", ".join(
                f"{lb} {c['rot_ratio']:.2f} / {c['trans_ratio']:.2f}"
                if "rot_ratio" in c
                else f"{lb} missing"
                for lb, c in t["estimators"].items()
            )
            lines.append(
                f"| {t['name']} | {t['factor']} = {_value_text(t['value'])} | "
                f"{t['ratio']:g}x | {ratios} | {'yes' if t['pass'] else 'no'} |"
            )
        lines.append("")
    for name, f in summary["factors"].items():
        lines += _factor_lines(name, f, folder)
    if summary["presets"]:
        names = list(summary["presets"])
        labels = list(next(iter(summary["presets"].values()))["estimators"])
        lines += [
            "### Tracker presets",
            "",
            f"![presets]({folder}/presets.png)",
            "",
            "Mean rotation error (deg) / translation error (mm) / NRMSE with each preset:",
            "",
            "| estimator | " + " | ".join(names) + " |",
            "|---" * (len(names) + 1) + "|",
        ]
        for lb in labels:
            cells = []
            for n in names:
                e = summary["presets"][n]["estimators"].get(lb)
                cells.append(
                    "–"
                    if e is None
                    else f"{e['rot_err_mean_deg']['mean']:.3f} / "
                    f"{e['trans_err_mean_mm']['mean']:.3f} / {e['nrmse']['mean']:.4f}"
                )
            lines.append(f"| {lb} | " + " | ".join(cells) + " |")
        lines.append("")
        for n in names:
            r = summary["presets"][n]["ranking"]
            paper = "holds" if r["paper_holds"] else "flips"
            lines.append(
                f"- `{n}`: by NRMSE {' < '.join(r['nrmse'])}; by rotation error "
                f"{' < '.join(r['rot_err_mean_deg'])}; the paper's ranking {paper} "
                f"({' < '.join(r['paper_order'])})."
            )
        lines.append("")
    if summary["recovery"]:
        rec = spec.recovery
        lines += [
            "### Recovery after an occlusion burst",
            "",
            f"![recovery]({folder}/recovery.png)",
            "",
            f"A still head; every sample from {rec.burst_start_s:g} s to "
            f"{rec.burst_start_s + rec.burst_s:g} s missing, during which the head turns by "
            f"{rec.hold_deg:g} deg about z and shifts by 1 mm, then holds still. Level: "
            f"the 95th percentile of the rotation error (mean over {rec.smooth_ms:g} ms) over "
            "0.3 s; recovery: the time after the burst until that error stays within "
            f"{rec.factor:g} x its level before the burst + {rec.slack_deg:g} deg; mean and "
            "largest over the seeds.",
            "",
            "| estimator | recovery mean (s) | recovery max (s) | never | error before / "
            "after (deg) |",
            "|---|---|---|---|---|",
        ]
        for lb, r in summary["recovery"].items():
            mean = "–" if r["recovery_s_mean"] is None else f"{r['recovery_s_mean']:.3f}"
            mx = "–" if r["recovery_s_max"] is None else f"{r['recovery_s_max']:.3f}"
            lines.append(
                f"| {lb} | {mean} | {mx} | {r['never']} | "
                f"{r['before_deg']:.3f} / {r['after_deg']:.3f} |"
            )
        lines.append("")
    return "\n".join(lines) + "\n"
