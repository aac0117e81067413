"""Replaying a long recording: a 1-hour 1 kHz trace (3.6 million rows) into a 4 s scan.

Usage::

    python benchmarks/bench_replay.py [--hours 1.0] [--rate-hz 1000] [--scan-s 4.0]

Writes the recording (mrisim's trace CSV, a random walk) to a temporary
folder, then times, each from a fresh start of the file cache:

- ``replay``: ``mrisim validate`` and the run's preparation of a scenario
  replaying it (``time_offset_s`` half-way) into a scan of ``--scan-s``
  (800 spokes at TR 5 ms for 4 s): the file read, the true pose at every
  spoke and tracker sample, and the oracle's pose at every spoke, as the
  scan asks for them one by one;
- ``trace``: ``mrisim trace FILE`` (the summary of the whole recording).

Each should take at most 10 s.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time
from pathlib import Path

import numpy as np

from mrisim.cli import main
from mrisim.estimators import build_estimator
from mrisim.motion.formats import registry
from mrisim.run.builder import check_scenario, parse_scenario, prepare


def write_recording(path: Path, *, hours: float, rate_hz: float) -> int:
    """A random-walk trace in mrisim's CSV (``t_s, tx_mm, ..., rz_deg``); its row count."""
    n = int(round(hours * 3600 * rate_hz))
    rng = np.random.default_rng(0)
    with path.open("w") as fh:
        fh.write("t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg\n")
        for lo in range(0, n, 500_000):
            hi = min(lo + 500_000, n)
            steps = rng.normal(0.0, 2e-3, (hi - lo, 6))
            walk = np.cumsum(steps, axis=0) / np.sqrt(n / 1e3)
            block = np.column_stack([np.arange(lo, hi) / rate_hz, walk])
            np.savetxt(fh, block, delimiter=",", fmt="%.6f")
    return n


def time_replay(path: Path, *, scan_s: float, duration_s: float) -> float:
    """Seconds to validate, prepare and ask the oracle for every spoke of the replayed scan."""
    registry._LOADED.clear()
    n_spokes = int(round(scan_s / 5e-3))
    data = {
        "name": "long_replay",
        "phantom": "acr_slice1",
        "image": {"n": 32, "fov_mm": 250.0},
        "acquisition": {"n_spokes": n_spokes, "tr_ms": 5.0},
        "motion": [{"type": "replay", "file": str(path), "time_offset_s": duration_s / 2}],
        "estimators": ["oracle"],
    }
    t0 = time.perf_counter()
    scenario = parse_scenario(data, source="bench_replay")
    check_scenario(scenario)
    inputs = prepare(scenario)
    oracle = build_estimator(scenario.estimators[0], truth=inputs.motion, where="bench")
    oracle.reset(inputs.setup)
    for t in inputs.scanner.spoke_times_s:
        oracle.predict(float(t))
    return time.perf_counter() - t0


def time_trace(path: Path) -> float:
    """Seconds of ``mrisim trace FILE`` (in this process)."""
    registry._LOADED.clear()
    out = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out):
        code = main(["trace", str(path)])
    elapsed = time.perf_counter() - t0
    if code != 0:
        raise SystemExit(f"mrisim trace exited {code}")
    return elapsed


def main_bench() -> None:
    """Write the recording, time both, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--rate-hz", type=float, default=1000.0)
    parser.add_argument("--scan-s", type=float, default=4.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "long.csv"
        t0 = time.perf_counter()
        n = write_recording(path, hours=args.hours, rate_hz=args.rate_hz)
        size_mb = path.stat().st_size / 1e6
        print(f"recording: {n} rows, {size_mb:.0f} MB, written in {time.perf_counter() - t0:.1f} s")
        replay = time_replay(path, scan_s=args.scan_s, duration_s=args.hours * 3600)
        print(f"replay into a {args.scan_s:g} s scan (validate, prepare, oracle): {replay:.2f} s")
        trace = time_trace(path)
        print(f"mrisim trace: {trace:.2f} s")
        verdict = "ok" if max(replay, trace) <= 10.0 else "SLOWER than 10 s"
        print(f"limit 10 s each: {verdict}")


if __name__ == "__main__":
    main_bench()
