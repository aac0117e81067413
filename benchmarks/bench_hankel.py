"""Benchmark of the Hankel estimator's window solve (per prediction), cold and warm.

Tracker: 4 points, 2 orientation vectors, sigma 0.1, one sample per 5 ms spoke,
h = 1. Motion: still, a nod (rotation about x) with a shift, still again.

    python benchmarks/bench_hankel.py            # w = 10, 30, 60, 100; cvxpy at w = 10
    python benchmarks/bench_hankel.py --quick    # w = 10, 30, few predictions, no cvxpy
    python benchmarks/bench_hankel.py --json     # one JSON object, nothing else
    python benchmarks/bench_hankel.py --solver ipm   # another solver (default active)
    python benchmarks/bench_hankel.py --dropout 0.05 # 5% of the entries missing
    python benchmarks/bench_hankel.py --no-compile   # skip the compile-cost measurement

With ``--dropout P`` each entry of a sample (never the first sample's) is
missing with probability P; the table is that of the samples with dropouts,
and the same run also times the same samples without them (same noise), so
that the slowdown is a ratio measured in one run (``no_dropout``,
``dropout_ratio`` in the JSON; the ``w`` mapping has the layout it has
without the flag). The two estimators run side by side, one prediction each
in turn, so that they share the machine's load.

The numba kernels' one-off compilation is measured apart from the timed
predictions (``compile`` in the JSON): in a child process with an empty
``NUMBA_CACHE_DIR`` (what a fresh installation pays once, in the estimator's
first ``reset``), and in a second child on the cache the first one left
(what every later process pays to load it). Not with ``--quick`` or
``--no-compile``.

Each run also times the ADMM (``baseline``) on the same predictions, so the
speed-up is measured in one run, and (not with ``--quick``) compares the
solver's predictions with the "fully converged optimum" of the issue: the
first three warm ones with a tight ADMM solve (``tol = 1e-9``;
``max_error_deg/mm``), and all the timed ones with the active-set solver at
tight tolerances (``dec_tol = 1e-14``, CG to 1e-10; ``chain_error_deg/mm``).

BLAS runs single-threaded (``OPENBLAS_NUM_THREADS=1`` unless already set): the
window solvers' matrices are small, and a threaded BLAS on a shared machine
spends far longer waiting for its threads than computing. Do the same in a
real-time loop.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from mrisim.estimators.hankel import HankelEstimator, feasible_bounds  # noqa: E402
from mrisim.estimators.hankel.options import ActiveOptions, AdmmOptions  # noqa: E402
from mrisim.estimators.hankel.params import SOLVER_NAMES  # noqa: E402
from mrisim.geometry.so3 import rotation_angle_deg  # noqa: E402
from mrisim.tracker.model import TrackerConfig, simulate_tracking  # noqa: E402


class NodWithStillPeriods:
    """Still for 0.2 s, a 5 degree nod with a 2 mm shift over 0.4 s, then still."""

    def rotations_translations(self, t_s):
        t = np.asarray(t_s, dtype=np.float64)
        phase = np.clip((t - 0.2) / 0.4, 0.0, 1.0)
        bump = np.sin(np.pi * phase) ** 2
        rot = Rotation.from_rotvec(np.outer(np.deg2rad(5.0) * bump, [1.0, 0.0, 0.0])).as_matrix()
        d = np.outer(bump, [0.0, 2.0, 1.0])
        return rot, d


def _time_predictions(est, setup, samples, start, n):
    est.reset(setup)
    times = []
    for i, s in enumerate(samples[: start + n]):
        est.update(s)
        if i >= start:
            t0 = time.perf_counter()
            est.predict(s.t_s + setup.period_s)
            times.append(time.perf_counter() - t0)
    return np.array(times) * 1e3, np.array(est.iterations)


def _cvxpy_ms(setup, samples, w, start):
    from mrisim.estimators.hankel.reference import cvxpy_window

    y = np.array([s.y for s in samples[start - w : start + 1]])
    b = setup.observation_matrix
    eps = feasible_bounds(y, b, setup.noise_sigma)
    t0 = time.perf_counter()
    cvxpy_window(y, b, eps, 1)
    return (time.perf_counter() - t0) * 1e3


TIGHT = ActiveOptions(dec_tol=1e-14, drop_tol=1e-10, cg_tol=1e-10, cg_tol_max=1e-10, max_cg=2000)
TIGHT_ADMM = AdmmOptions(tol=1e-9, max_iter=200_000)


def _accuracy(setup, samples, w, start, n, solver, reference="admm"):
    """Largest prediction error (deg, mm) of ``n`` warm predictions against a tight solve.

    ``reference``: ``"admm"`` (the :data:`TIGHT_ADMM` options) or ``"active"``
    (the :data:`TIGHT` options).
    """
    est = HankelEstimator(window=w, solver=solver)
    if reference == "admm":
        ref = HankelEstimator(window=w, solver="admm", admm=TIGHT_ADMM)
    else:
        ref = HankelEstimator(window=w, active=TIGHT)
    est.reset(setup)
    ref.reset(setup)
    deg, mm = [], []
    for i, s in enumerate(samples[: start + n + 1]):
        est.update(s)
        ref.update(s)
        if i > start:  # the first prediction is cold
            a, b = est.predict(s.t_s + setup.period_s), ref.predict(s.t_s + setup.period_s)
            deg.append(rotation_angle_deg(a.rotation, b.rotation))
            mm.append(float(np.abs(a.translation_mm - b.translation_mm).max()))
    return max(deg), max(mm)


def _n_warm(quick: bool) -> int:
    return 6 if quick else 30


def _time_interleaved(chains, start, n):
    """:func:`_time_predictions` for several (estimator, setup, samples) at once, interleaved.

    Each sample time, every chain takes its sample and then predicts, in an
    order that rotates from one time to the next, so that the chains share
    the machine's load alike: on a busy machine their ratio is then far
    steadier than that of two runs one after the other.
    """
    for est, setup, _ in chains:
        est.reset(setup)
    times = [[] for _ in chains]
    for i in range(start + n):
        order = list(range(len(chains)))
        order = order[i % len(order) :] + order[: i % len(order)]
        for c in order:
            est, setup, samples = chains[c]
            est.update(samples[i])
            if i >= start:
                t0 = time.perf_counter()
                est.predict(samples[i].t_s + setup.period_s)
                times[c].append(time.perf_counter() - t0)
    return [
        (np.array(t) * 1e3, np.array(est.iterations))
        for t, (est, _, _) in zip(times, chains, strict=True)
    ]


def _warm_row(warm_ms, iters, est, solver):
    return {
        "warm_median_ms": float(np.median(warm_ms[1:])),  # the first one is cold
        "warm_p95_ms": float(np.percentile(warm_ms[1:], 95)),
        "iterations": float(np.mean(iters[1:])),
        "fallbacks": int(sum(m != solver for m in est.methods[1:])),
    }


def _timings(setup, samples, w, start, quick, solver, twin=None):
    """The row of one w; with ``twin`` (setup, samples), also the twin's warm row, interleaved."""
    n_warm = _n_warm(quick)
    n_cold = 2 if quick else (6 if w <= 30 else 3)
    est = HankelEstimator(window=w, solver=solver)
    if twin is None:
        warm_ms, iters = _time_predictions(est, setup, samples, start, n_warm)
        twin_row = None
    else:
        other = HankelEstimator(window=w, solver=solver)
        (warm_ms, iters), (twin_ms, twin_iters) = _time_interleaved(
            [(est, setup, samples), (other, *twin)], start, n_warm
        )
        twin_row = _warm_row(twin_ms, twin_iters, other, solver)
    cold_ms, _ = _time_predictions(
        HankelEstimator(window=w, warm_start=False, solver=solver), setup, samples, start, n_cold
    )
    row = {**_warm_row(warm_ms, iters, est, solver), "cold_median_ms": float(np.median(cold_ms))}
    row = {
        k: row[k]
        for k in ("warm_median_ms", "warm_p95_ms", "cold_median_ms", "iterations", "fallbacks")
    }
    return row if twin is None else (row, twin_row)


_COMPILE_CHILD = """
import json, time
t0, c0 = time.perf_counter(), time.process_time()
from mrisim.estimators.hankel.warmup import compile_kernels
compile_kernels()
print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}))
"""


def compile_cost() -> dict:
    """Import and compile the kernels in a child with an empty numba cache, then load them.

    Returns the wall and CPU seconds of each (``fresh_*``: compiling,
    ``cached_*``: loading the cache the first child wrote).
    """
    out = {}
    with tempfile.TemporaryDirectory(prefix="mrisim-numba-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("fresh", "cached"):
            done = subprocess.run(
                [sys.executable, "-c", _COMPILE_CHILD],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            figures = json.loads(done.stdout.strip().splitlines()[-1])
            out[f"{label}_wall_s"], out[f"{label}_cpu_s"] = figures["wall_s"], figures["cpu_s"]
    return out


def _tracking(dropout: float):
    rng = np.random.default_rng(0)
    config = TrackerConfig(dropout_probability=dropout)
    return simulate_tracking(NodWithStillPeriods(), config, 1.2, rng)


def run(quick: bool, solver: str = "active", dropout: float = 0.0, compile: bool = True) -> dict:
    setup, samples = _tracking(dropout)
    clean = _tracking(0.0) if dropout > 0 else None
    for kind in {solver, "admm"}:  # compile / load kernels
        _time_predictions(HankelEstimator(window=6, solver=kind), setup, samples, 6, 2)
    sizes = [10, 30] if quick else [10, 30, 60, 100]
    out, base, plain = {}, {}, {}
    for w in sizes:
        start = int(max(w, 0.25 / setup.period_s))  # predictions start in the nod
        if clean is None:
            out[str(w)] = _timings(setup, samples, w, start, quick, solver)
        else:
            out[str(w)], row = _timings(setup, samples, w, start, quick, solver, twin=clean)
            plain[str(w)] = {k: row[k] for k in ("warm_median_ms", "warm_p95_ms", "iterations")}
        out[str(w)]["cvxpy_ms"] = None if (quick or w > 10) else _cvxpy_ms(setup, samples, w, start)
        if not quick:
            deg, mm = _accuracy(setup, samples, w, start, 3, solver)
            out[str(w)]["max_error_deg"], out[str(w)]["max_error_mm"] = deg, mm
            if solver == "active":
                deg, mm = _accuracy(setup, samples, w, start, _n_warm(quick), solver, "active")
                out[str(w)]["chain_error_deg"], out[str(w)]["chain_error_mm"] = deg, mm
        if solver != "admm":
            base[str(w)] = _timings(setup, samples, w, start, quick, "admm")
    result = {"solver": solver, "w": out}
    if base:
        result["baseline"] = {"solver": "admm", "w": base}
    if clean is not None:
        result["dropout"] = dropout
        result["no_dropout"] = {"w": plain}
        result["dropout_ratio"] = {
            w: out[w]["warm_median_ms"] / plain[w]["warm_median_ms"] for w in plain
        }
    if compile and not quick:
        result["compile"] = compile_cost()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="w = 10, 30 only; few predictions")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--solver", choices=SOLVER_NAMES, default="active", help="window solver (default active)"
    )
    parser.add_argument(
        "--dropout",
        type=float,
        default=0.0,
        help="probability that an entry is missing (also times the same samples without)",
    )
    parser.add_argument(
        "--no-compile", action="store_true", help="skip the one-off compile-cost measurement"
    )
    args = parser.parse_args()
    if not 0.0 <= args.dropout < 1.0:
        parser.error("--dropout: must be in [0, 1)")
    result = run(args.quick, args.solver, args.dropout, compile=not args.no_compile)
    if args.json:
        print(json.dumps(result))
        return
    if args.dropout:
        print(f"dropout {args.dropout:g}: each entry missing with that probability")
    base = result.get("baseline", {}).get("w", {})
    print(f"solver {result['solver']}; 'admm x': the ADMM's warm median over this one, same run")
    print(
        f"{'w':>4} {'warm med ms':>12} {'warm p95 ms':>12} {'cold med ms':>12} "
        f"{'iterations':>10} {'fallbacks':>9} {'max deg':>8} {'max mm':>8} {'chain deg':>9} "
        f"{'chain mm':>8} {'cvxpy ms':>9} {'admm ms':>8} {'admm x':>7}"
    )
    for w, row in result["w"].items():
        cvx = "-" if row["cvxpy_ms"] is None else f"{row['cvxpy_ms']:.0f}"
        deg = f"{row['max_error_deg']:.4f}" if "max_error_deg" in row else "-"
        mm = f"{row['max_error_mm']:.4f}" if "max_error_mm" in row else "-"
        cdeg = f"{row['chain_error_deg']:.1e}" if "chain_error_deg" in row else "-"
        cmm = f"{row['chain_error_mm']:.1e}" if "chain_error_mm" in row else "-"
        admm = base.get(w, {}).get("warm_median_ms")
        admm_ms = "-" if admm is None else f"{admm:.1f}"
        ratio = "-" if admm is None else f"{admm / row['warm_median_ms']:.1f}"
        print(
            f"{w:>4} {row['warm_median_ms']:12.1f} {row['warm_p95_ms']:12.1f} "
            f"{row['cold_median_ms']:12.1f} {row['iterations']:10.0f} {row['fallbacks']:9d} "
            f"{deg:>8} {mm:>8} {cdeg:>9} {cmm:>8} {cvx:>9} {admm_ms:>8} {ratio:>7}"
        )
    if "no_dropout" in result:
        print("same samples without dropouts, same run:")
        for w, row in result["no_dropout"]["w"].items():
            print(
                f"{w:>4} warm median {row['warm_median_ms']:.2f} ms (p95 {row['warm_p95_ms']:.2f}, "
                f"{row['iterations']:.0f} iterations); with dropouts "
                f"{result['w'][w]['warm_median_ms']:.2f} ms: ratio {result['dropout_ratio'][w]:.2f}"
            )
    if "compile" in result:
        c = result["compile"]
        print(
            f"numba kernels, one-off, outside the timed predictions: compiling with an empty "
            f"cache {c['fresh_wall_s']:.1f} s wall ({c['fresh_cpu_s']:.1f} s CPU); loading "
            f"the cache {c['cached_wall_s']:.1f} s wall ({c['cached_cpu_s']:.1f} s CPU)"
        )


if __name__ == "__main__":
    main()
