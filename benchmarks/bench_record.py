"""The Scanner's recording: batched against spoke by spoke, coils against one coil.

Usage::

    python benchmarks/bench_record.py [--spokes N] [--repeats 3] [--check] [--json]

Two rows of issue 27's table, each a ratio measured in this one run, the
things compared interleaved repeat by repeat (medians of ``--repeats``):

- ``coils / 1 coil``: recording every spoke of ``scenarios/receive_chain.yaml``
  (shortened to ``--spokes``) through its coil array against through one
  uniform coil, per spoke, both batched as :meth:`Scanner.record` records
  (goal: at most 8x, linear in the channels written);
- ``record / whole k-space``: recording every spoke of
  ``scenarios/quickstart.yaml`` against the phantom's k-space of the whole
  trajectory at once (goal: at most 1.3x).

The per-spoke recording (the loop before batching, one
``ReceiveChain.signal`` per spoke) is timed beside each, for the before/after
figure. The applied poses are the ``static`` estimator's, computed once: the
estimator's own time is not part of the recording. Times are the process's
CPU time (single-threaded work; on a shared machine wall time counts the
others' work too). ``--check`` exits 1 when a
ratio is over its goal. BLAS runs single-threaded, as the ``mrisim`` command
runs it.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from mrisim.geometry.pose import Pose  # noqa: E402
from mrisim.run.builder import prepare  # noqa: E402
from mrisim.scanner.prospective import ProspectiveScan  # noqa: E402
from mrisim.scanner.receive import ReceiveChain  # noqa: E402
from mrisim.scenario import load_scenario, parse_scenario  # noqa: E402

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

#: Goals of issue 27's table (a ratio may be at most this).
GOALS = {"coils / 1 coil": 8.0, "record / whole k-space": 1.3}


def _prepare(name: str, spokes: int | None, estimators: list[str]):
    path = SCENARIOS / name
    data = load_scenario(path).model_dump(mode="json")
    if spokes is not None:
        data["acquisition"]["n_spokes"] = spokes
    data["estimators"] = estimators
    data["retrospective"] = {"enabled": False}
    return prepare(parse_scenario(data, source=str(path), base_dir=path.parent))


def _poses(prep) -> tuple[list[Pose], list[Pose]]:
    """The static estimator's applied poses and the true poses of every spoke."""
    entry = prep.estimators[0]
    scan = ProspectiveScan(entry.build(), prep.setup, prep.all_samples, label=entry.label)
    applied = [scan.next_pose(float(t))[0] for t in prep.spoke_times_s]
    truth = [
        Pose(r, d) for r, d in zip(prep.true_rotations, prep.true_translations_mm, strict=True)
    ]
    return truth, applied


def _batched(prep, chain: ReceiveChain, truth, applied) -> Callable[[], object]:
    k = np.stack([prep.kx, prep.ky])
    return lambda: chain.signal_spokes(prep.physics, k, truth, applied)


def _per_spoke(prep, chain: ReceiveChain, truth, applied) -> Callable[[], object]:
    def run() -> None:
        for s in range(prep.kx.shape[0]):
            k = np.stack([prep.kx[s], prep.ky[s]])
            chain.signal(prep.physics, k, truth[s], applied[s])

    return run


def _interleaved(jobs: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Median CPU time (s) of each job, the jobs run in turn in every repeat.

    CPU time of this process, not wall time: the recording is single-threaded,
    and on a shared machine the wall time counts the other processes too.
    """
    times: dict[str, list[float]] = {name: [] for name in jobs}
    for _ in range(repeats):
        for name, job in jobs.items():
            t = time.process_time()
            job()
            times[name].append(time.process_time() - t)
    return {name: float(np.median(v)) for name, v in times.items()}


def run(spokes: int, repeats: int) -> dict[str, float]:
    """ms per spoke of each recording and the two ratios."""
    out: dict[str, float] = {}
    rc = _prepare("receive_chain.yaml", spokes, ["static"])
    truth, applied = _poses(rc)
    one = replace(rc.receive, coils=None)
    n_coils = rc.receive.n_coils
    jobs = {
        "receive_chain: 1 coil, batched": _batched(rc, one, truth, applied),
        f"receive_chain: {n_coils} coils, batched": _batched(rc, rc.receive, truth, applied),
        "receive_chain: 1 coil, per spoke": _per_spoke(rc, one, truth, applied),
        f"receive_chain: {n_coils} coils, per spoke": _per_spoke(rc, rc.receive, truth, applied),
    }
    for name, seconds in _interleaved(jobs, repeats).items():
        out[f"{name} (ms/spoke)"] = seconds * 1e3 / spokes
    qs = _prepare("quickstart.yaml", None, ["static"])
    truth, applied = _poses(qs)
    jobs = {
        "quickstart: record, batched": _batched(qs, qs.receive, truth, applied),
        "quickstart: whole k-space": lambda: qs.phantom.kspace(qs.kx, qs.ky),
        "quickstart: record, per spoke": _per_spoke(qs, qs.receive, truth, applied),
    }
    for name, seconds in _interleaved(jobs, repeats).items():
        out[f"{name} (s)"] = seconds
    out["coils / 1 coil"] = (
        out[f"receive_chain: {n_coils} coils, batched (ms/spoke)"]
        / out["receive_chain: 1 coil, batched (ms/spoke)"]
    )
    out["coils / 1 coil, per spoke"] = (
        out[f"receive_chain: {n_coils} coils, per spoke (ms/spoke)"]
        / out["receive_chain: 1 coil, per spoke (ms/spoke)"]
    )
    out["record / whole k-space"] = (
        out["quickstart: record, batched (s)"] / out["quickstart: whole k-space (s)"]
    )
    out["record / whole k-space, per spoke"] = (
        out["quickstart: record, per spoke (s)"] / out["quickstart: whole k-space (s)"]
    )
    return out


def main() -> None:
    """Run the benchmark, print the figures, and with ``--check`` exit 1 over a goal."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spokes", type=int, default=100, help="receive_chain's spokes")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--check", action="store_true", help="exit 1 when a ratio is over its goal")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    out = run(args.spokes, args.repeats)
    over = [name for name, goal in GOALS.items() if out[name] > goal]
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for name, value in out.items():
            goal = f"  (goal <= {GOALS[name]:g})" if name in GOALS else ""
            print(f"{name:<44}{value:>10.3f}{goal}")
        for name in over:
            print(f"over its goal: {name} = {out[name]:.2f} > {GOALS[name]:g}")
    if args.check and over:
        sys.exit(1)


if __name__ == "__main__":
    main()
