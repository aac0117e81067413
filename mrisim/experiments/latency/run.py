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

import time
from collections.abc import Generator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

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
from mrisim.experiments.runner import (
    Batch,
    FileExperiment,
    Results,
    RunContext,
)
from mrisim.experiments.traces import track_motion, tracker_samples
from mrisim.parallel import longest_first
from mrisim.run.builder import parse_scenario, run_scenario
from mrisim.run.folder import write_json
from mrisim.run.metrics import pose_errors
from mrisim.tracker.samples import TrackerSetup

__all__ = [
    "LatencyExperiment",
    "LatencyTrace",
    "LatencyRow",
    "ImagingRow",
    "TuningRow",
    "run_latency",
    "track_latencies",
]


@dataclass(frozen=True)
class LatencyTrace:
    """One (tracker, trace): its samples, the scored spoke times and the truth there.

    Attributes
    ----------
    setup : TrackerSetup
        The reference geometry and noise the estimators get.
    t_s, y : ndarray
        Sample times (s) and measured samples.
    spoke_index : ndarray of int
        The scored spokes' indices (after the warm-up).
    spokes_s : ndarray
        Their times (s).
    rot_true, d_true : ndarray, shape (n, 3, 3) and (n, 3)
        The true pose at each scored spoke.
    recording : bool
        A real recording (else synthetic).
    """

    setup: TrackerSetup
    t_s: NDArray[np.float64]
    y: NDArray[np.float64]
    spoke_index: NDArray[np.int64]
    spokes_s: NDArray[np.float64]
    rot_true: NDArray[np.float64]
    d_true: NDArray[np.float64]
    recording: bool = True


@dataclass(frozen=True)
class LatencyResult:
    """One estimator on one trace (:func:`track_latencies`).

    Attributes
    ----------
    rot_deg, trans_mm : list of float
        Mean rotation (deg) and translation (mm) errors, one per latency.
    n : int
        Scored spokes.
    update_ms, predict_ms : float
        Median ``update`` time per sample and ``predict`` time at the first latency (ms).
    """

    rot_deg: list[float]
    trans_mm: list[float]
    n: int
    update_ms: float
    predict_ms: float


@dataclass(frozen=True)
class LatencyRow:
    """One row of ``table.csv``: an estimator on a (tracker, trace) at one latency."""

    tracker: str
    trace: str
    role: str
    estimator: str
    latency_spokes: int
    latency_ms: float
    rot_err_mean_deg: float
    trans_err_mean_mm: float
    update_ms: float
    predict_ms: float
    n_scored: int


@dataclass(frozen=True)
class ImagingRow:
    """One row of ``imaging.csv``: an estimator's image at one latency."""

    latency_spokes: int
    latency_ms: float
    estimator: str
    nrmse: float
    rot_err_mean_deg: float
    trans_err_mean_mm: float


@dataclass(frozen=True)
class TuningRow:
    """One tuning grid point of an estimator, in ``summary.json``'s ``tuning``."""

    estimator: str
    params: dict[str, Any]
    score: float
    chosen: bool


def _simulate(spec: LatencySpec) -> dict[tuple[str, str], LatencyTrace]:
    """Every (tracker, trace): samples, scored spoke times and the truth there."""
    traces = [*spec.recordings, *spec.synthetic]
    seeds = np.random.SeedSequence(spec.seed).spawn(len(traces) * len(spec.trackers))
    out: dict[tuple[str, str], LatencyTrace] = {}
    k = 0
    for tracker in spec.trackers:
        config = tracker.config()
        for i, trace in enumerate(traces):
            rng = np.random.default_rng(seeds[k])
            k += 1
            kind = "recordings" if i < len(spec.recordings) else "synthetic"
            where = (
                f"{spec.source}: {kind}[{i if kind == 'recordings' else i - len(spec.recordings)}]"
            )
            tracked = track_motion(
                trace.motion,
                config=config,
                duration_s=spec.duration_s,
                rng=rng,
                base_dir=spec.base_dir,
                where=where,
            )
            m = np.arange(int(spec.duration_s / spec.spoke_s) + 1)
            spokes = m * spec.spoke_s
            keep = (spokes >= spec.warmup_s) & (spokes <= spec.duration_s)
            rot, d = tracked.motion.rotations_translations(spokes[keep])
            out[(tracker.name, trace.name)] = LatencyTrace(
                setup=tracked.setup,
                t_s=tracked.t_s,
                y=tracked.y,
                spoke_index=m[keep],
                spokes_s=spokes[keep],
                rot_true=rot,
                d_true=d,
                recording=kind == "recordings",
            )
    return out


def track_latencies(
    estimator: EstimatorSpec,
    search_dir: Path | None,
    trace: LatencyTrace,
    latencies_s: list[float],
    every: int,
) -> LatencyResult:
    """One estimator on one trace, predicting every scored spoke at every latency.

    Returns the mean rotation (deg) and translation (mm) errors per latency,
    the median ``update`` time per sample and the median ``predict`` time at
    the first latency (ms) (:class:`LatencyResult`).
    """
    est = build_estimator(estimator, search_dir=search_dir)
    samples = tracker_samples(trace.t_s, trace.y, 0.0)
    scored = trace.spoke_index % every == 0
    spokes = trace.spokes_s[scored]
    t_next = np.append(trace.t_s[1:], np.inf)
    ranges = [
        (
            np.searchsorted(spokes - lat, trace.t_s - 1e-9),
            np.searchsorted(spokes - lat, t_next - 1e-9),
        )
        for lat in latencies_s
    ]
    rot = np.full((len(latencies_s), spokes.size, 3, 3), np.nan)
    tr = np.full((len(latencies_s), spokes.size, 3), np.nan)
    upd_ms: list[float] = []
    pred_ms: list[float] = []
    est.reset(trace.setup)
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
    rot_deg: list[float] = []
    trans_mm: list[float] = []
    for j in range(len(latencies_s)):
        # every scored spoke is predicted (warmup_s exceeds the largest latency); a
        # non-finite prediction makes the mean NaN rather than dropping the spoke
        r_err, t_err = pose_errors(rot[j], tr[j], trace.rot_true[scored], trace.d_true[scored])
        rot_deg.append(float(np.mean(r_err)))
        trans_mm.append(float(np.mean(t_err)))
    return LatencyResult(
        rot_deg=rot_deg,
        trans_mm=trans_mm,
        n=int(spokes.size),
        update_ms=float(np.median(upd_ms)),
        predict_ms=float(np.median(pred_ms)) if pred_ms else float("nan"),
    )


def _score(res: LatencyResult, ref: LatencyResult) -> float:
    """Mean over latencies of (rot / rot_ref + trans / trans_ref) / 2; inf if not finite."""
    r = np.array(res.rot_deg) / np.array(ref.rot_deg)
    t = np.array(res.trans_mm) / np.array(ref.trans_mm)
    score = float(np.mean(0.5 * (r + t)))
    return score if np.isfinite(score) else float("inf")


def _imaging(spec: LatencySpec, chosen: dict[str, EstimatorSpec]) -> list[ImagingRow]:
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
                ImagingRow(
                    latency_spokes=lat,
                    latency_ms=lat * spec.spoke_ms,
                    estimator=label,
                    nrmse=float(res.nrmse),
                    rot_err_mean_deg=float(np.mean(res.rot_err_deg)),
                    trans_err_mean_mm=float(np.mean(res.trans_err_mm)),
                )
            )
    return rows


def _dicts(rows: Sequence[Any]) -> list[dict[str, Any]]:
    """Typed rows as the mappings the tables, figures and summary are written from."""
    return [asdict(r) for r in rows]


class LatencyExperiment(FileExperiment):
    """A latency study as :func:`~mrisim.experiments.runner.run_experiment` runs it.

    Two batches: every tuning grid point on the tuning recording, then the
    chosen parameters on every other (tracker, trace); the imaging part runs
    after them, in this process.
    """

    kind: ClassVar[str] = "latency"
    loader = staticmethod(load_latency)

    def batches(self, ctx: RunContext) -> Generator[Batch, Results, None]:
        """Tuning on the tuning recording, then evaluation everywhere else."""
        spec = self.spec
        self.traces = traces = _simulate(spec)
        lat_s = [lat * spec.spoke_s for lat in spec.latencies_spokes]
        self.tune_key = tune_key = (spec.trackers[0].name, spec.tune_on)
        every = {e.label: e.predict_every or spec.predict_every for e in spec.estimators}

        # 1. tuning: every grid point on the tuning recording
        grid: dict[str, list[tuple[dict[str, Any], EstimatorSpec]]] = {}
        for i, e in enumerate(spec.estimators):
            where = f"{spec.source}: estimators[{i}]"
            grid[e.label] = [
                (p, with_params(e.estimator, p, where=where, base_dir=spec.base_dir))
                for p in e.variants()
            ]
        jobs = [
            ((label, j), (est, spec.base_dir, traces[tune_key], lat_s, every[label]))
            for label, variants in grid.items()
            for j, (_, est) in enumerate(variants)
        ]
        tuned = yield Batch(track_latencies, jobs, f"latency {spec.name}: tuning")
        self.tuning_rows: list[TuningRow] = []
        self.chosen: dict[str, EstimatorSpec] = {}
        self.chosen_params: dict[str, dict[str, Any]] = {}
        best_of: dict[str, int] = {}
        # the reference first, so that the others are scored against its chosen variant
        ref_runs = [tuned[(spec.reference, j)] for j in range(len(grid[spec.reference]))]
        ref = ref_runs[int(np.argmin([_score(r, ref_runs[0]) for r in ref_runs]))]
        for label, variants in grid.items():
            scores = [_score(tuned[(label, j)], ref) for j in range(len(variants))]
            best = best_of[label] = int(np.argmin(scores))
            self.chosen[label] = variants[best][1]
            self.chosen_params[label] = variants[best][0]
            for j, (p, _) in enumerate(variants):
                self.tuning_rows.append(TuningRow(label, p, scores[j], j == best))

        # 2. evaluation: the chosen parameters on every other (tracker, trace)
        jobs = [
            ((key, label), (est, spec.base_dir, traces[key], lat_s, every[label]))
            for key in traces
            if key != tune_key
            for label, est in self.chosen.items()
        ]
        # the longest first, by each chosen variant's step times on the tuning recording
        step_ms = {
            label: tuned[(label, best_of[label])].update_ms
            + len(lat_s) * np.nan_to_num(tuned[(label, best_of[label])].predict_ms)
            for label in self.chosen
        }
        jobs = longest_first(jobs, lambda key: step_ms[key[1]] * traces[key[0]].t_s.size)
        self.n_eval_jobs = len(jobs)
        evaluated = yield Batch(track_latencies, jobs, f"latency {spec.name}: evaluation")
        for label in self.chosen:
            evaluated[(tune_key, label)] = tuned[(label, best_of[label])]
        self.evaluated = evaluated

    def rows(self) -> list[LatencyRow]:
        """One row per (tracker, trace), estimator and latency."""
        spec = self.spec
        rows = []
        for (tracker, trace), t in self.traces.items():
            if trace == spec.tune_on:
                role = "tuning"
            else:
                role = "recording" if t.recording else "synthetic"
            for label in self.chosen:
                res = self.evaluated[((tracker, trace), label)]
                for j, lat in enumerate(spec.latencies_spokes):
                    rows.append(
                        LatencyRow(
                            tracker=tracker,
                            trace=trace,
                            role=role,
                            estimator=label,
                            latency_spokes=lat,
                            latency_ms=lat * spec.spoke_ms,
                            rot_err_mean_deg=res.rot_deg[j],
                            trans_err_mean_mm=res.trans_mm[j],
                            update_ms=res.update_ms,
                            predict_ms=res.predict_ms,
                            n_scored=res.n,
                        )
                    )
        return rows

    def write(self, folder: Path, rows: Sequence[Any], ctx: RunContext) -> dict:
        """``table.csv``, ``imaging.csv``, the figures, ``summary.json``, the README section."""
        spec = self.spec
        table = _dicts(rows)
        imaging = _dicts(_imaging(spec, self.chosen)) if spec.imaging is not None else []
        regret = no_regret(table)
        ratios = step_ratios(table, tracker=spec.trackers[0].name)
        summary = {
            "name": spec.name,
            "tune_on": spec.tune_on,
            "tune_tracker": spec.trackers[0].name,
            "chosen_params": self.chosen_params,
            "tuning": _dicts(self.tuning_rows),
            "no_regret": regret,
            "step_ratios_to_ukf": ratios,
            "imaging": imaging,
            "wall_s": round(ctx.wall_s(), 1),
            "workers": ctx.worker_count(max(self.n_eval_jobs, 1)),
            "latencies_spokes": spec.latencies_spokes,
            "spoke_ms": spec.spoke_ms,
            "trackers": {t.name: t.period_ms for t in spec.trackers},
        }
        write_rows_csv(folder / "table.csv", table)
        if imaging:
            write_rows_csv(folder / "imaging.csv", imaging)
        figures = []
        for tracker in spec.trackers:
            name = f"latency_{tracker.name}.png"
            latency_figure(folder / name, spec, table, tracker.name)
            figures.append(name)
        summary["figures"] = figures
        write_json(folder / "summary.json", summary)
        (folder / "latency_section.md").write_text(
            section_markdown(spec, table, summary, ctx.out.name)
        )
        return summary

    def closing_line(self, rows: Sequence[Any], result: dict, ctx: RunContext) -> str:
        """Rows written."""
        return f"{len(rows)} rows ({ctx.where_run(max(self.n_eval_jobs, 1))})"


#: Run a latency study file and write its tables, figures and summary; returns the summary written
#: to ``summary.json`` (:func:`~mrisim.experiments.runner.run_file`).
run_latency = LatencyExperiment.run
