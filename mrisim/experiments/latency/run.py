"""Running a latency study: tune on one recording, evaluate everywhere, image at three latencies.

One tracking pass serves every latency. The tracker delivers each sample
``L`` after its time stamp, so before the spoke at ``T`` an estimator has the
samples stamped at or before ``T - L`` (the feeding rule of :mod:`mrisim.estimators.feed`
with a fixed latency). :func:`track_latencies` therefore updates the
estimator sample by sample and, after sample ``n``, predicts every scored
spoke ``T`` with ``t_n + L <= T < t_(n+1) + L``, for every latency ``L``:
the predictions of one run per latency, since ``predict`` does not change
an estimator's state (the contract): exactly for the filters (the tests
compare ``ukf`` and ``imm``); for the Hankel estimators within the window
solver's tolerance, since each keeps one warm start per horizon and the
latencies' horizons overlap with a slower tracker. With a tracker at one
sample per spoke the horizon is ``L``; with a slower tracker it runs from
``L`` to ``L`` plus one sample period, as on a scanner.

Protocol. Every estimator's tuning grid (every combination of its ``tune``
values) is tracked on the recording ``tune_on`` with the first tracker; the
combination with the least mean, over the latencies, of
``(rot / rot_ref + trans / trans_ref) / 2`` (``ref`` the reference
estimator's errors on the same recording and latency) is chosen, and only
that combination is evaluated on the other traces and trackers. Results on
the tuning recording are reported as such and take no part in the ranking.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from mrisim.config import load_yaml
from mrisim.estimators import EstimatorSpec, build_estimator
from mrisim.experiments.latency.figures import latency_figure
from mrisim.experiments.latency.report import (
    no_regret,
    section_markdown,
    step_ratios,
    write_rows_csv,
)
from mrisim.experiments.latency.spec import LatencySpec, load_latency, with_params
from mrisim.experiments.parallel import parallel_map, worker_count
from mrisim.experiments.traces import tracker_samples
from mrisim.motion.model import build_motion, check_reach
from mrisim.output import atomic_output_dir, check_output_dir
from mrisim.run.builder import run_scenario
from mrisim.run.folder import write_json
from mrisim.run.metrics import pose_errors
from mrisim.scenario import parse_scenario
from mrisim.tracker.model import simulate_tracking

__all__ = ["run_latency", "track_latencies", "Trace"]

Trace = dict[str, Any]


def _simulate(spec: LatencySpec) -> dict[tuple[str, str], Trace]:
    """Every (tracker, trace): samples, scored spoke times and the truth there."""
    traces = [*spec.recordings, *spec.synthetic]
    seeds = np.random.SeedSequence(spec.seed).spawn(len(traces) * len(spec.trackers))
    out: dict[tuple[str, str], Trace] = {}
    k = 0
    for tracker in spec.trackers:
        config = tracker.tracker.to_config(tracker.period_ms)
        for i, trace in enumerate(traces):
            rng = np.random.default_rng(seeds[k])
            k += 1
            kind = "recordings" if i < len(spec.recordings) else "synthetic"
            where = (
                f"{spec.source}: {kind}[{i if kind == 'recordings' else i - len(spec.recordings)}]"
            )
            motion = build_motion(
                trace.motion,
                duration_s=spec.duration_s,
                rng=rng,
                base_dir=spec.base_dir,
                where=where,
            )
            check_reach(motion, spec.duration_s, where=where)
            setup, samples = simulate_tracking(motion, config, spec.duration_s, rng)
            m = np.arange(int(spec.duration_s / spec.spoke_s) + 1)
            spokes = m * spec.spoke_s
            keep = (spokes >= spec.warmup_s) & (spokes <= spec.duration_s)
            rot, d = motion.rotations_translations(spokes[keep])
            out[(tracker.name, trace.name)] = {
                "setup": setup,
                "t_s": np.array([s.t_s for s in samples]),
                "y": np.array([s.y for s in samples]),
                "spoke_index": m[keep],
                "spokes_s": spokes[keep],
                "rot_true": rot,
                "d_true": d,
                "recording": kind == "recordings",
            }
    return out


def track_latencies(
    estimator: EstimatorSpec,
    search_dir: Path | None,
    trace: Trace,
    latencies_s: list[float],
    every: int,
) -> dict[str, Any]:
    """One estimator on one trace, predicting every scored spoke at every latency.

    Returns the mean rotation (deg) and translation (mm) errors per latency,
    the median ``update`` time per sample and the median ``predict`` time at
    the first latency (ms).
    """
    est = build_estimator(estimator, search_dir=search_dir)
    samples = tracker_samples(trace["t_s"], trace["y"], 0.0)
    scored = trace["spoke_index"] % every == 0
    spokes = trace["spokes_s"][scored]
    t_next = np.append(trace["t_s"][1:], np.inf)
    ranges = [
        (
            np.searchsorted(spokes - lat, trace["t_s"] - 1e-9),
            np.searchsorted(spokes - lat, t_next - 1e-9),
        )
        for lat in latencies_s
    ]
    rot = np.full((len(latencies_s), spokes.size, 3, 3), np.nan)
    tr = np.full((len(latencies_s), spokes.size, 3), np.nan)
    upd_ms: list[float] = []
    pred_ms: list[float] = []
    est.reset(trace["setup"])
    for n, sample in enumerate(samples):
        t0 = time.perf_counter()
        est.update(sample)
        upd_ms.append((time.perf_counter() - t0) * 1e3)
        for j, (lo, hi) in enumerate(ranges):
            for k in range(lo[n], hi[n]):
                t0 = time.perf_counter()
                pose = est.predict(float(spokes[k]))
                if j == 0:
                    pred_ms.append((time.perf_counter() - t0) * 1e3)
                rot[j, k] = pose.rotation
                tr[j, k] = pose.translation_mm
    out: dict[str, Any] = {"rot_deg": [], "trans_mm": [], "n": int(spokes.size)}
    for j in range(len(latencies_s)):
        # every scored spoke is predicted (warmup_s exceeds the largest latency); a
        # non-finite prediction makes the mean NaN rather than dropping the spoke
        r_err, t_err = pose_errors(
            rot[j], tr[j], trace["rot_true"][scored], trace["d_true"][scored]
        )
        out["rot_deg"].append(float(np.mean(r_err)))
        out["trans_mm"].append(float(np.mean(t_err)))
    out["update_ms"] = float(np.median(upd_ms))
    out["predict_ms"] = float(np.median(pred_ms)) if pred_ms else float("nan")
    return out


def _score(res: dict[str, Any], ref: dict[str, Any]) -> float:
    """Mean over latencies of (rot / rot_ref + trans / trans_ref) / 2; inf if not finite."""
    r = np.array(res["rot_deg"]) / np.array(ref["rot_deg"])
    t = np.array(res["trans_mm"]) / np.array(ref["trans_mm"])
    score = float(np.mean(0.5 * (r + t)))
    return score if np.isfinite(score) else float("inf")


def _jobs_run(jobs, workers, progress, desc):  # noqa: ANN001, ANN202 - thin wrapper
    return dict(parallel_map(track_latencies, jobs, workers=workers, progress=progress, desc=desc))


def _imaging(spec: LatencySpec, chosen: dict[str, EstimatorSpec]) -> list[dict[str, Any]]:
    """NRMSE of the imaging scenario at each of its latencies, with the chosen parameters."""
    assert spec.imaging is not None
    path = (spec.base_dir or Path.cwd()) / spec.imaging.scenario
    base = load_yaml(path, what="scenario")
    rows = []
    for lat in spec.imaging.latencies_spokes:
        data = dict(base)
        tracker = dict(data.get("tracker") or {})
        tracker["latency_ms"] = lat * spec.spoke_ms
        data["tracker"] = tracker
        data["estimators"] = ["oracle"] + [
            {"kind": e.kind, "name": e.label, "params": dict(e.params)} for e in chosen.values()
        ]
        scenario = parse_scenario(data, source=f"{path} (latency {lat})", base_dir=path.parent)
        run = run_scenario(scenario)
        for label, res in run.estimators.items():
            rows.append(
                {
                    "latency_spokes": lat,
                    "latency_ms": lat * spec.spoke_ms,
                    "estimator": label,
                    "nrmse": float(res.nrmse),
                    "rot_err_mean_deg": float(np.mean(res.rot_err_deg)),
                    "trans_err_mean_mm": float(np.mean(res.trans_err_mm)),
                }
            )
    return rows


def run_latency(
    path: str | Path,
    *,
    out_dir: Path | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> dict:
    """Run a latency study file and write its tables, figures and summary.

    Raises
    ------
    MrisimInputError
        A bad study file, before anything is run or written.
    """
    t_start = time.perf_counter()
    spec = load_latency(path)
    out = Path(out_dir) if out_dir is not None else spec.output_dir()
    where = "--out" if out_dir is not None else f"{spec.source}: output"
    check_output_dir(out, where=where)
    traces = _simulate(spec)
    lat_s = [lat * spec.spoke_s for lat in spec.latencies_spokes]
    tune_key = (spec.trackers[0].name, spec.tune_on)
    every = {e.label: e.predict_every or spec.predict_every for e in spec.estimators}

    # 1. tuning: every grid point on the tuning recording
    grid: dict[str, list[tuple[dict[str, Any], EstimatorSpec]]] = {}
    for i, e in enumerate(spec.estimators):
        grid[e.label] = [
            (
                p,
                with_params(
                    e.estimator, p, where=f"{spec.source}: estimators[{i}]", base_dir=spec.base_dir
                ),
            )
            for p in e.variants()
        ]
    jobs = [
        ((label, j), (est, spec.base_dir, traces[tune_key], lat_s, every[label]))
        for label, variants in grid.items()
        for j, (_, est) in enumerate(variants)
    ]
    tuned = _jobs_run(jobs, workers, progress, f"latency {spec.name}: tuning")
    tuning_rows = []
    chosen: dict[str, EstimatorSpec] = {}
    chosen_params: dict[str, dict[str, Any]] = {}
    # the reference first, so that the others are scored against its chosen variant
    ref_runs = [tuned[(spec.reference, j)] for j in range(len(grid[spec.reference]))]
    ref = ref_runs[int(np.argmin([_score(r, ref_runs[0]) for r in ref_runs]))]
    for label, variants in grid.items():
        scores = [_score(tuned[(label, j)], ref) for j in range(len(variants))]
        best = int(np.argmin(scores))
        chosen[label] = variants[best][1]
        chosen_params[label] = variants[best][0]
        for j, (p, _) in enumerate(variants):
            tuning_rows.append(
                {"estimator": label, "params": p, "score": scores[j], "chosen": j == best}
            )

    # 2. evaluation: the chosen parameters on every other (tracker, trace)
    jobs = [
        ((key, label), (est, spec.base_dir, traces[key], lat_s, every[label]))
        for key in traces
        if key != tune_key
        for label, est in chosen.items()
    ]
    evaluated = _jobs_run(jobs, workers, progress, f"latency {spec.name}: evaluation")
    for label in chosen:
        best = next(j for j, r in enumerate(tuning_rows_for(tuning_rows, label)) if r["chosen"])
        evaluated[(tune_key, label)] = tuned[(label, best)]

    rows = []
    for (tracker, trace), t in traces.items():
        role = (
            "tuning" if trace == spec.tune_on else ("recording" if t["recording"] else "synthetic")
        )
        for label in chosen:
            res = evaluated[((tracker, trace), label)]
            for j, lat in enumerate(spec.latencies_spokes):
                rows.append(
                    {
                        "tracker": tracker,
                        "trace": trace,
                        "role": role,
                        "estimator": label,
                        "latency_spokes": lat,
                        "latency_ms": lat * spec.spoke_ms,
                        "rot_err_mean_deg": res["rot_deg"][j],
                        "trans_err_mean_mm": res["trans_mm"][j],
                        "update_ms": res["update_ms"],
                        "predict_ms": res["predict_ms"],
                        "n_scored": res["n"],
                    }
                )
    imaging = _imaging(spec, chosen) if spec.imaging is not None else []
    regret = no_regret(rows)
    ratios = step_ratios(rows, tracker=spec.trackers[0].name)
    wall_s = time.perf_counter() - t_start
    summary = {
        "name": spec.name,
        "tune_on": spec.tune_on,
        "tune_tracker": spec.trackers[0].name,
        "chosen_params": chosen_params,
        "tuning": tuning_rows,
        "no_regret": regret,
        "step_ratios_to_ukf": ratios,
        "imaging": imaging,
        "wall_s": round(wall_s, 1),
        "workers": worker_count(workers, max(len(jobs), 1)),
        "latencies_spokes": spec.latencies_spokes,
        "spoke_ms": spec.spoke_ms,
        "trackers": {t.name: t.period_ms for t in spec.trackers},
    }
    with atomic_output_dir(out, kind="latency study", where=where) as tmp:
        write_rows_csv(tmp / "table.csv", rows)
        write_rows_csv(tmp / "imaging.csv", imaging) if imaging else None
        figures = []
        for tracker in spec.trackers:
            name = f"latency_{tracker.name}.png"
            latency_figure(tmp / name, spec, rows, tracker.name)
            figures.append(name)
        summary["figures"] = figures
        write_json(tmp / "summary.json", summary)
        (tmp / "latency_section.md").write_text(section_markdown(spec, rows, summary, out.name))
    if progress:
        print(
            f"[latency {spec.name}] {len(rows)} rows in {wall_s:.1f} s wall -> {out}",
            file=sys.stderr,
        )
    return summary


def tuning_rows_for(rows: list[dict[str, Any]], label: str) -> list[dict[str, Any]]:
    """The tuning rows of one estimator, in grid order."""
    return [r for r in rows if r["estimator"] == label]
