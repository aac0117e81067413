"""Survey of bad input: hundreds of malformed scenarios through the command line, tabulated.

    python benchmarks/bad_input_survey.py [--cases 300] [--seed 0] [--family NAME ...]

Each case starts from a small valid scenario and breaks it one way: a value
replaced by junk (wrong type, NaN, inf, huge, negative, empty), a key removed or
added, the YAML text damaged (truncated, a byte flipped, a duplicate key,
deep nesting, an alias bomb), or the file re-encoded. Every case is validated
and, when validate accepts it, run (tiny: 16 x 16, 12 spokes). The table counts
the outcomes per kind of damage; the only acceptable ones are "ran" (exit 0,
results written) and "refused" (exit 2, one line, nothing written). Anything
else (a traceback, another exit status, validate and run disagreeing, more than
one line) is listed in full.

Further families are fixed lists of cases, each with its own table
(:data:`FAMILIES`): "outputs and collisions" (every file mrisim writes by the
one output rule: a user's file, the input itself, a missing folder, a wrong
extension, a second writer, a huge grid) and "signals" (SIGINT, SIGTERM and
SIGKILL sent to a real ``python -m mrisim.cli`` process at each stage). A
family's acceptable outcomes are "ran" (where the case should run),
"refused (one line, exit 2)" with nothing touched, "interrupted (one line,
130/143, nothing left)" and, for SIGKILL, "killed" with no worker left and the
temporary folder removed by the next run; anything else is UNEXPECTED.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import fcntl
import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from collections import Counter, defaultdict
from collections.abc import Callable
from pathlib import Path

import yaml

from mrisim.cli import main

BASE = {
    "name": "survey",
    "seed": 1,
    "image": {"n": 16, "fov_mm": 250.0},
    "acquisition": {"n_spokes": 12, "tr_ms": 5.0, "ordering": "golden"},
    "recon": {"method": "adjoint", "density": "ramp"},
    "motion": [
        {"type": "nod", "axis": "z", "amplitude_deg": 3.0, "onset_s": 0.0, "duration_s": 0.05},
        {"type": "drift", "rate_mm_per_s": [1.0, 0.0, 0.0]},
    ],
    "tracker": {"sigma_mm": 0.1, "sigma_vectors": 0.01, "dropout_probability": 0.05},
    "estimators": ["oracle", "static", {"kind": "ukf", "params": {"nu": 1e-4}}],
}

JUNK = [
    None,
    True,
    False,
    0,
    -1,
    1,
    2**63,
    2**70,
    -(2**70),
    0.5,
    -0.5,
    1e-300,
    1e300,
    float("nan"),
    float("inf"),
    -float("inf"),
    "",
    "x",
    "64",
    "1e3",
    "nan",
    [],
    [1],
    [[1, 2]],
    {},
    {"a": 1},
    "../../etc/passwd",
    "os:system",
    "\u0000",
    "é" * 3,
]


def leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from leaves(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from leaves(v, (*path, i))
    if path:
        yield path


def set_at(node, path, value):
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def delete_at(node, path):
    for p in path[:-1]:
        node = node[p]
    del node[path[-1]]


def mutate(rng: random.Random) -> tuple[str, bytes]:
    data = copy.deepcopy(BASE)
    detail = ""
    kind = rng.choice(
        ["junk value", "junk value", "junk value", "remove key", "add key", "text", "encoding"]
    )
    paths = list(leaves(data))
    if kind == "junk value":
        path, value = rng.choice(paths), rng.choice(JUNK)
        set_at(data, path, value)
        detail = f"{'.'.join(map(str, path))} = {value!r}"
    elif kind == "remove key":
        delete_at(data, rng.choice(paths))
    elif kind == "add key":
        target = rng.choice([p for p in paths if isinstance(_get(data, p), dict)] or [()])
        node = _get(data, target) if target else data
        node[rng.choice(["colour", "fov", "n_spoke", "type", "params"])] = rng.choice(JUNK)
    text = yaml.safe_dump(data, allow_unicode=True, sort_keys=False)
    if kind == "text":
        how = rng.choice(["truncate", "flip", "duplicate", "deep", "bomb", "tab"])
        if how == "truncate":
            text = text[: rng.randrange(len(text))]
        elif how == "flip":
            i = rng.randrange(len(text))
            text = text[:i] + rng.choice(":-[]{}&*!|>'\"%@`\t") + text[i + 1 :]
        elif how == "duplicate":
            text += "seed: 7\n"
        elif how == "deep":
            text += "x: " + "[" * 3000 + "]" * 3000 + "\n"
        elif how == "bomb":
            text = (
                "b0: &b0 [x, x, x, x, x, x, x, x, x, x]\n"
                + "".join(f"b{i + 1}: &b{i + 1} [{', '.join([f'*b{i}'] * 10)}]\n" for i in range(9))
                + text
            )
        else:
            text = text.replace("  ", "\t", 1)
        kind = f"text: {how}"
    raw = text.encode("utf-8")
    if kind == "encoding":
        how = rng.choice(["utf-16", "latin-1 bytes", "bom", "binary"])
        raw = {
            "utf-16": text.encode("utf-16"),
            "latin-1 bytes": text.replace("survey", "surv\xe9y").encode("latin-1"),
            "bom": b"\xef\xbb\xbf" + raw,
            "binary": bytes(rng.randrange(256) for _ in range(200)),
        }[how]
        kind = f"encoding: {how}"
    return kind, raw, detail


def _get(node, path):
    for p in path:
        node = node[p]
    return node


# --------------------------------------------------------------------------- scenario-file families
#
# The families "feature pairs" (the pairwise covering array of tests/run/test_feature_pairs.py),
# "recording size and shape", "hostile plug-ins" and "silent-wrong checks": each case is the
# files of its folder ("scenario.yaml" among them), validated and run as the mutations are
# (classify); registered in FAMILIES below.

#: A case of these families: its name and the files of its folder ("scenario.yaml" among them).
FileCase = tuple[str, dict[str, bytes]]

TINY = {
    "name": "survey",
    "seed": 1,
    "phantom": "acr_slice1",
    "image": {"n": 16, "fov_mm": 250.0},
    "acquisition": {"n_spokes": 40, "tr_ms": 5.0},
    "estimators": ["none"],
}


def _scenario_file(**changes) -> bytes:
    data = copy.deepcopy(TINY)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key].update(value)
        else:
            data[key] = value
    return yaml.safe_dump(data, sort_keys=False).encode()


def _trace_csv(n: int, rate_hz: float, *, extra: str = "") -> bytes:
    import numpy as np

    rng = np.random.default_rng(0)
    rows = np.column_stack([np.arange(n) / rate_hz, np.cumsum(rng.normal(0, 1e-3, (n, 6)), 0)])
    buf = io.StringIO()
    buf.write("t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg" + extra + "\n")
    np.savetxt(buf, rows if not extra else np.column_stack([rows, rows[:, 1]]), "%.6f", ",")
    return buf.getvalue().encode()


def _replay(file: str, **keys) -> list[dict]:
    return [{"type": "replay", "file": file, **keys}]


def recording_cases() -> list[FileCase]:
    """Recordings long and short, in and out of the scan's time, with odd columns."""
    import numpy as np

    par = io.StringIO()
    np.savetxt(par, np.random.default_rng(1).normal(0, 1e-3, (10**6, 6)), "%.6g")
    rad = b"t,x,y,z,a,b,c\n0,0,0,0,0,0,0\n1,0,0,0,30,0,0\n"
    cols = {"time": "t", "translation": ["x", "y", "z"], "rotation_columns": ["a", "b", "c"]}
    return [
        (
            "1e6 rows at 10 kHz (csv) into 0.2 s",
            {
                "m.csv": _trace_csv(10**6, 1e4),
                "scenario.yaml": _scenario_file(motion=_replay("m.csv", time_offset_s=50.0)),
            },
        ),
        (
            "1e6 rows (.par, TR 0.1 ms) into 0.2 s",
            {
                "m.par": par.getvalue().encode(),
                "scenario.yaml": _scenario_file(motion=_replay("m.par", sample_period_s=1e-4)),
            },
        ),
        (
            "2 rows",
            {
                "m.csv": _trace_csv(2, 10.0),
                "scenario.yaml": _scenario_file(motion=_replay("m.csv")),
            },
        ),
        (
            "1 row",
            {
                "m.csv": _trace_csv(1, 10.0),
                "scenario.yaml": _scenario_file(motion=_replay("m.csv")),
            },
        ),
        (
            "time_offset_s past the end (warns)",
            {
                "m.csv": _trace_csv(100, 100.0),
                "scenario.yaml": _scenario_file(motion=_replay("m.csv", time_offset_s=5.0)),
            },
        ),
        (
            "a column twice",
            {
                "m.csv": _trace_csv(100, 100.0, extra=",tx_mm"),
                "scenario.yaml": _scenario_file(motion=_replay("m.csv")),
            },
        ),
        (
            "radian columns of 30 rad",
            {
                "m.csv": rad,
                "scenario.yaml": _scenario_file(
                    motion=_replay("m.csv", format="csv", columns={**cols, "angle_unit": "rad"})
                ),
            },
        ),
        (
            "time going back at row 400000 of 1e6",
            {
                "m.csv": _trace_csv(10**6, 1e4).replace(b"\n40.000000,", b"\n39.000000,", 1),
                "scenario.yaml": _scenario_file(motion=_replay("m.csv")),
            },
        ),
    ]


PLUGIN = """
import sys
import numpy as np
from mrisim.geometry.pose import Pose


class Plain:
    name = "plain"

    def reset(self, setup):
        pass

    def update(self, sample):
        pass

    def predict(self, t_s):
        return Pose.identity()
"""


def _plugin(source: str, kind: str) -> dict[str, bytes]:
    return {
        f"{kind.split(':')[0]}.py": source.encode(),
        "scenario.yaml": _scenario_file(estimators=["none", kind]),
    }


def plugin_cases() -> list[FileCase]:
    """Plug-ins that break, lie, ask for the truth or damage the process's streams."""
    method = "    def predict(self, t_s):\n        return Pose.identity()"

    def with_predict(body: str) -> str:
        return PLUGIN.replace(method, "    def predict(self, t_s):\n        " + body)

    return [
        ("syntax error", _plugin("class Broken(:\n    pass\n", "broken:Broken")),
        ("raises while importing", _plugin("raise RuntimeError('licence')\n", "raising:X")),
        ("non-ASCII class", _plugin(PLUGIN.replace("class Plain", "class Ünï"), "uni:Ünï")),
        (
            "needs_truth = True",
            _plugin(
                PLUGIN.replace('name = "plain"', 'name = "plain"\n    needs_truth = True'),
                "tr:Plain",
            ),
        ),
        (
            "closes stdout",
            _plugin(
                PLUGIN.replace(
                    "    def reset(self, setup):\n        pass",
                    "    def reset(self, setup):\n        sys.stdout.close()",
                ),
                "closer:Plain",
            ),
        ),
        (
            "prints on every spoke",
            _plugin(
                with_predict("print('x' * 200)\n        return Pose.identity()"), "noisy:Plain"
            ),
        ),
        (
            "a 1e300 mm translation",
            _plugin(
                with_predict("return Pose(np.eye(3), np.array([1e300, 0.0, 0.0]))"), "far:Plain"
            ),
        ),
        (
            "a NaN rotation",
            _plugin(
                with_predict("return Pose(np.full((3, 3), np.nan), np.zeros(3))"), "nanrot:Plain"
            ),
        ),
        ("predict raises", _plugin(with_predict("raise ZeroDivisionError"), "raiser:Plain")),
    ]


def silent_wrong_cases() -> list[FileCase]:
    """Inputs that ran to a wrong result without a word."""
    line = [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [100.0, 1e-3, 0.0], [150.0, 0.0, 1e-3]]
    return [
        (
            "points collinear within 1e-3 mm",
            {
                "scenario.yaml": _scenario_file(
                    tracker={"points_mm": line, "vectors": []}, estimators=["static"]
                )
            },
        ),
        (
            "points collinear within 1e-9 mm",
            {
                "scenario.yaml": _scenario_file(
                    tracker={
                        "points_mm": [[p[0], p[1] * 1e-6, p[2] * 1e-6] for p in line],
                        "vectors": [],
                    },
                    estimators=["static"],
                )
            },
        ),
        (
            "noise_sigma: 1e300",
            {"scenario.yaml": _scenario_file(acquisition={"noise_sigma": 1e300})},
        ),
        ("snr: 1e-300", {"scenario.yaml": _scenario_file(acquisition={"snr": 1e-300})}),
        (
            "n_spokes: 0100 (read as 100)",
            {"scenario.yaml": _scenario_file().replace(b"n_spokes: 40", b"n_spokes: 0100")},
        ),
        (
            "hankel window 60 on 40 spokes",
            {
                "scenario.yaml": _scenario_file(
                    estimators=[{"kind": "hankel", "params": {"window": 60}}]
                )
            },
        ),
        (
            "snr with the 3D acr phantom",
            {"scenario.yaml": _scenario_file(phantom="acr", acquisition={"snr": 20.0})},
        ),
        (
            "a zero-intensity phantom",
            {
                "dark.yaml": b"name: dark\nshapes:\n"
                b"  - {type: disk, radius_mm: 90.0, intensity: 0.0}\n",
                "scenario.yaml": _scenario_file(phantom="dark.yaml"),
            },
        ),
    ]


def feature_pair_cases() -> list[FileCase]:
    """The pairwise covering array of tests/run/test_feature_pairs.py, as scenario files."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "tests" / "run" / "test_feature_pairs.py"
    spec = importlib.util.spec_from_file_location("feature_pairs", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return [
        (
            "pair " + ", ".join(f"{k}={v}" for k, v in case.items() if v not in (None, False)),
            {
                "feature_plugin.py": module.PLUGIN.encode(),
                "scenario.yaml": yaml.safe_dump(module.scenario_of(case)).encode(),
            },
        )
        for case in module.CASES
    ]


def _files_family(cases: Callable[[], list[FileCase]]) -> Callable[[], list[Case]]:
    """A family of file cases as FAMILIES holds them: each case classified in its folder."""

    def family() -> list[Case]:
        def case_fn(files: dict[str, bytes]) -> Callable[[Path], tuple[str, str]]:
            def run(folder: Path) -> tuple[str, str]:
                for name, data in files.items():
                    if name != "scenario.yaml":
                        (folder / name).write_bytes(data)
                return classify(folder, files["scenario.yaml"])

            return run

        return [(name, case_fn(files)) for name, files in cases()]

    return family


def run_cli(argv: list[str]) -> tuple[int | str, list[str]]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            status = main(argv)
        except BaseException as exc:  # what must never happen: something escaping main
            return f"escaped {type(exc).__name__}", [str(exc)]
    return status, err.getvalue().strip().splitlines()


def classify(folder: Path, raw: bytes) -> tuple[str, str]:
    path = folder / "scenario.yaml"
    path.write_bytes(raw)
    out = folder / "out"
    v_status, v_err = run_cli(["validate", str(path)])
    r_status, r_err = run_cli(["run", str(path), "--out", str(out), "--no-progress"])
    if r_status == 0 and v_status == 0 and (out / "metrics.json").exists():
        return "ran", ""
    if r_status == 2 and v_status == 2 and len(r_err) == 1 and len(v_err) == 1 and not out.exists():
        return "refused (one line, exit 2)", r_err[0]
    if r_status == 1 and v_status == 0 and len(r_err) == 1 and "failed" in r_err[0]:
        return "an estimator failed (one line, exit 1)", r_err[0]
    return "UNEXPECTED", f"validate {v_status} {v_err[-1:]}; run {r_status} {r_err[-1:]}"


# --------------------------------------------------------------------------- fixed families

#: A case of a fixed family: its name and what it does in a fresh folder -> (outcome, message).
Case = tuple[str, Callable[[Path], tuple[str, str]]]

REFUSED = "refused (one line, exit 2)"
RAN = "ran"
INTERRUPTED = "interrupted (one line, 130/143, nothing left)"
ESTIMATOR_FAILED = "an estimator failed (one line, exit 1)"
KILLED = "killed (workers gone, the next run clears up)"

TRACE_CSV = "t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg\n" + "".join(
    f"{0.1 * i:.1f},{0.01 * i},0,0,0,0,{0.02 * i}\n" for i in range(20)
)


def _scenario(folder: Path, *plugins: str, n_spokes: int = 12, motion=None) -> Path:
    data = copy.deepcopy(BASE)
    data["acquisition"]["n_spokes"] = n_spokes
    data["estimators"] = ["none", "static"] + [
        {"kind": f"survey_plugins:{p}", "name": p.lower()} for p in plugins
    ]
    if motion is not None:
        data["motion"] = motion
    path = folder / "scenario.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    (folder / "survey_plugins.py").write_text(PLUGINS)
    return path


def _sweep(folder: Path, grid: dict, output: str = "sw/table.csv") -> Path:
    spec = {"name": "sv", "scenario": "scenario.yaml", "output": output, "grid": grid}
    path = folder / "sweep.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _refusal(argv: list[str], untouched: dict[Path, bytes | None]) -> tuple[str, str]:
    """Run in this process; a refusal counts only if every file in ``untouched`` is as it was."""
    status, err = run_cli(argv)
    now = {p: (p.read_bytes() if p.is_file() else None) for p in untouched}
    if status == 2 and len(err) == 1 and now == untouched:
        return REFUSED, err[0]
    changed = [str(p.name) for p in untouched if now[p] != untouched[p]]
    return "UNEXPECTED", f"exit {status} {err[-1:]}; changed {changed}"


def _snapshot(*paths: Path) -> dict[Path, bytes | None]:
    return {p: (p.read_bytes() if p.is_file() else None) for p in paths}


def _trace_case(option: str, name: str | None, content: str | None = "mine\n"):
    def case(folder: Path) -> tuple[str, str]:
        rec = folder / "motion.csv"
        rec.write_text(TRACE_CSV)
        target = rec if name is None else folder / name
        if content is not None and name is not None and "/" not in name:
            target.write_text(content)
        return _refusal(["trace", str(rec), option, str(target)], _snapshot(rec, target))

    return case


def _trace_own_file(folder: Path) -> tuple[str, str]:
    rec = folder / "motion.csv"
    rec.write_text(TRACE_CSV)
    out = folder / "m.csv"
    first = run_cli(["trace", str(rec), "--to-csv", str(out), "--plot", str(folder / "m.png")])
    again = run_cli(["trace", str(rec), "--to-csv", str(out), "--plot", str(folder / "m.png")])
    if first[0] == again[0] == 0 and out.is_file():
        return RAN, ""
    return "UNEXPECTED", f"exit {first[0]}, {again[0]} {again[1][-1:]}"


def _sweep_onto_users_table(folder: Path) -> tuple[str, str]:
    _scenario(folder)
    sweep = _sweep(folder, {"seed": [0]})
    if run_cli(["sweep", str(sweep), "--no-progress", "--workers", "1"])[0] != 0:
        return "UNEXPECTED", "the sweep itself did not run"
    header = (folder / "sw" / "table.csv").read_text().splitlines()[0]
    mine = folder / "mine"
    mine.mkdir()
    (mine / "table.csv").write_text(header + "\n0,static,hand,entered,,,,,,\n")
    argv = ["sweep", str(sweep), "--out", str(mine), "--no-progress", "--workers", "1"]
    return _refusal(argv, _snapshot(mine / "table.csv"))


def _sweep_table_onto(output: str, replay: bool = False):
    def case(folder: Path) -> tuple[str, str]:
        trace = folder / "trace.csv"
        trace.write_text(TRACE_CSV)
        motion = [{"type": "replay", "file": "trace.csv"}] if replay else None
        scenario = _scenario(folder, motion=motion)
        sweep = _sweep(folder, {"seed": [0]}, output=output)
        argv = ["sweep", str(sweep), "--no-progress", "--workers", "1"]
        return _refusal(argv, _snapshot(scenario, trace, sweep))

    return case


def _held(lock: Path) -> int:
    lock.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(lock, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.write(fd, b"99999\n")
    return fd


def _second_writer(kind: str):
    def case(folder: Path) -> tuple[str, str]:
        scenario = _scenario(folder)
        if kind == "run":
            lock, argv = folder / ".res.mrisim-lock", ["run", str(scenario), "--out", "res"]
            watched = folder / "res" / "metrics.json"
        else:
            lock = folder / "sw" / ".table.csv.mrisim-lock"
            argv = ["sweep", str(_sweep(folder, {"seed": [0, 1]})), "--workers", "1"]
            watched = folder / "sw" / "table.csv"
        fd = _held(lock)
        try:
            with contextlib.chdir(folder):
                return _refusal([*argv, "--no-progress"], _snapshot(watched))
        finally:
            os.close(fd)

    return case


def _run_onto(what: str):
    def case(folder: Path) -> tuple[str, str]:
        scenario = _scenario(folder)
        target = folder / "target"
        if what == "a user's folder":
            target.mkdir()
            (target / "thesis.tex").write_text("precious")
            kept = target / "thesis.tex"
        else:
            target.write_text("notes")
            kept = target
        return _refusal(
            ["run", str(scenario), "--out", str(target), "--no-progress"], _snapshot(kept)
        )

    return case


def _study_onto_users_folder(folder: Path) -> tuple[str, str]:
    mine = folder / "mine"
    mine.mkdir()
    (mine / "data.csv").write_text("1\n")
    study = Path(__file__).resolve().parents[1] / "scenarios" / "studies" / "paper_fig1.yaml"
    argv = ["study", str(study), "--out", str(mine), "--no-progress", "--workers", "1"]
    return _refusal(argv, _snapshot(mine / "data.csv"))


def _huge_grid(grid: dict):
    def case(folder: Path) -> tuple[str, str]:
        _scenario(folder)
        sweep = _sweep(folder, grid)
        return _refusal(
            ["sweep", str(sweep), "--no-progress"], _snapshot(folder / "sw" / "table.csv")
        )

    return case


def _resume(grid: dict, nan_metrics: bool = False):
    """A sweep run twice: the second run must run no point (all are done)."""

    def case(folder: Path) -> tuple[str, str]:
        _scenario(folder)
        sweep = _sweep(folder, grid)
        argv = ["sweep", str(sweep), "--no-progress", "--workers", "1"]
        with _counted_points(nan_metrics=nan_metrics) as calls:
            first = run_cli(argv)
            n_first = len(calls)
            again = run_cli(argv)
        rerun = len(calls) - n_first
        rows = (folder / "sw" / "table.csv").read_text().count("\n") - 1
        n_points = len({json.dumps(v) for v in grid["seed"]})
        if first[0] == again[0] == 0 and rows == 2 * n_points and rerun == 0:
            return RAN, ""
        return "UNEXPECTED", (
            f"exit {first[0]}, {again[0]}; {rows} rows for {n_points} points, "
            f"{n_first} run, then {rerun} rerun"
        )

    return case


@contextlib.contextmanager
def _counted_points(*, nan_metrics: bool):
    """Count the points run (in this process, --workers 1); optionally make static's NaN."""
    import mrisim.experiments.sweep.run as sweep_run

    real, calls = sweep_run.run_point, []

    def counted(*args):
        calls.append(1)
        result = real(*args)
        if nan_metrics:
            result.metrics["static"] = dict.fromkeys(result.metrics["static"], float("nan"))
        return result

    sweep_run.run_point = counted
    try:
        yield calls
    finally:
        sweep_run.run_point = real


def _stale_partial(folder: Path) -> tuple[str, str]:
    scenario = _scenario(folder)
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = folder / f".res.partial-{dead.pid}-abc"
    stale.mkdir()
    (stale / "results.h5").write_bytes(bytes(1000))
    status, err = run_cli(["run", str(scenario), "--out", str(folder / "res"), "--no-progress"])
    if status == 0 and not stale.exists():
        return RAN, ""
    return "UNEXPECTED", f"exit {status}; stale partial {'left' if stale.exists() else 'gone'}"


def outputs_and_collisions_cases() -> list[Case]:
    """Every file mrisim writes, by the one output rule (each case in a fresh folder)."""
    return [
        ("trace --to-csv onto a user's CSV", _trace_case("--to-csv", "mine.csv")),
        ("trace --plot onto a user's PNG", _trace_case("--plot", "mine.png")),
        ("trace --to-csv onto its own input", _trace_case("--to-csv", None)),
        ("trace --to-csv into a missing folder", _trace_case("--to-csv", "no/m.csv", None)),
        ("trace --plot NAME.csv (wrong extension)", _trace_case("--plot", "m.csv", None)),
        ("trace --to-csv NAME.png (wrong extension)", _trace_case("--to-csv", "m.png", None)),
        ("trace onto its own earlier files", _trace_own_file),
        ("sweep onto a user's CSV with the sweep's header", _sweep_onto_users_table),
        ("sweep table = its base scenario", _sweep_table_onto("scenario.yaml")),
        ("sweep table = the trace it replays", _sweep_table_onto("trace.csv", replay=True)),
        ("sweep while another process writes the table", _second_writer("sweep")),
        ("run while another process writes the output", _second_writer("run")),
        ("run --out a user's folder", _run_onto("a user's folder")),
        ("run --out a file", _run_onto("a file")),
        ("study --out a user's folder", _study_onto_users_folder),
        ("sweep grid of 10^9 seeds", _huge_grid({"seed": {"range": [0, 10**9]}})),
        (
            "sweep grid of 10^3 x 10^3 points",
            _huge_grid(
                {"seed": {"range": [0, 1000]}, "tracker.sigma_mm": {"linspace": [0.01, 1.0, 1000]}}
            ),
        ),
        ("sweep grid with a repeated value, resumed", _resume({"seed": [0, 0, 1]})),
        ("sweep point with NaN metrics, resumed", _resume({"seed": [0]}, nan_metrics=True)),
        ("run beside a killed run's partial folder", _stale_partial),
    ]


PLUGINS = textwrap.dedent(
    """
    import os, pathlib, threading, time
    from mrisim.geometry.pose import Pose

    class Slow:
        name = "slow"
        def reset(self, setup):
            pass
        def update(self, sample):
            pathlib.Path(os.environ["SURVEY_FLAG"]).touch()
            time.sleep(0.05)
        def predict(self, t_s):
            return Pose.identity()

    class Lingers:
        name = "lingers"
        def reset(self, setup):
            threading.Thread(target=time.sleep, args=(3600,)).start()
        def update(self, sample):
            pass
        def predict(self, t_s):
            return Pose.identity()
    """
)

SLOW_HDF5 = textwrap.dedent(
    """
    import os, pathlib, runpy, time
    import h5py
    _create = h5py.Group.create_dataset
    def _slow(self, *args, **kwargs):
        pathlib.Path(os.environ["SURVEY_FLAG"]).touch()
        time.sleep(0.1)
        return _create(self, *args, **kwargs)
    h5py.Group.create_dataset = _slow
    runpy.run_module("mrisim.cli", run_name="__main__", alter_sys=True)
    """
)


def _start(folder: Path, argv: list[str], prelude: str | None = None) -> subprocess.Popen:
    root = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "SURVEY_FLAG": str(folder / "flag"), "PYTHONPATH": root}
    head = ["-c", prelude] if prelude else ["-m", "mrisim.cli"]
    return subprocess.Popen(
        [sys.executable, *head, *argv],
        cwd=folder,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc; Linux)."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                parents[int(entry.name)] = int(
                    (entry / "stat").read_text().rsplit(")", 1)[1].split()[1]
                )
    found, frontier = [], [pid]
    while frontier:
        kids = [p for p, pp in parents.items() if pp in frontier]
        found += kids
        frontier = kids
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _signal_case(
    sig: int | None, stage: str, *, command: str = "run", plugins: tuple[str, ...] = ()
):
    def case(folder: Path) -> tuple[str, str]:
        scenario = _scenario(folder, *plugins, n_spokes=400 if "Slow" in plugins else 12)
        earlier = None
        if command == "run" and sig is not None:
            run_cli(["run", str(scenario), "--out", str(folder / "res"), "--no-progress"])
            earlier = (folder / "res" / "metrics.json").read_bytes()
        if command == "sweep":
            argv = ["sweep", str(_sweep(folder, {"seed": [0, 1, 2, 3]})), "--workers", "2"]
        else:
            argv = ["run", str(scenario), "--out", "res"]
        proc = _start(folder, [*argv, "--no-progress"], SLOW_HDF5 if stage == "hdf5" else None)
        if sig is None:  # no signal: the process must end by itself
            try:
                _, err = proc.communicate(timeout=120)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
                return "UNEXPECTED", "still running 120 s after it started"
            done = (folder / "res" / "metrics.json").is_file()
            return (RAN, "") if proc.returncode == 0 and done else ("UNEXPECTED", err[-200:])
        end = time.monotonic() + 120
        while not (folder / "flag").exists() and proc.poll() is None and time.monotonic() < end:
            time.sleep(0.02)
        if proc.poll() is not None or not (folder / "flag").exists():
            proc.kill()
            return "UNEXPECTED", "the stage was not reached"
        below = _descendants(proc.pid)
        proc.send_signal(sig)
        try:
            _, err = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            return "UNEXPECTED", "still running 120 s after the signal"
        lines = err.strip().splitlines()
        end = time.monotonic() + 15
        while any(_alive(p) for p in below) and time.monotonic() < end:
            time.sleep(0.1)
        left = [p for p in below if _alive(p)]
        for p in left:
            with contextlib.suppress(ProcessLookupError):
                os.kill(p, signal.SIGKILL)
        partials = [p.name for p in folder.iterdir() if ".partial-" in p.name]
        intact = earlier is None or (folder / "res" / "metrics.json").read_bytes() == earlier
        if sig == signal.SIGKILL:  # nothing can run: the workers must go, the next run clean up
            if command == "run":
                run_cli(["run", str(scenario), "--out", str(folder / "res"), "--no-progress"])
                partials = [p.name for p in folder.iterdir() if ".partial-" in p.name]
            ok = not left and not partials
            return (KILLED, "") if ok else ("UNEXPECTED", f"left {left}, {partials}")
        ok = (
            proc.returncode == 128 + sig
            and len(lines) == 1
            and not left
            and not partials
            and intact
        )
        if ok:
            return INTERRUPTED, lines[0]
        return "UNEXPECTED", f"exit {proc.returncode} {lines[-1:]}; left {left}, {partials}"

    return case


def signals_cases() -> list[Case]:
    """Real signals to a real ``python -m mrisim.cli`` process, stage by stage."""
    return [
        ("SIGINT while simulating", _signal_case(signal.SIGINT, "sim", plugins=("Slow",))),
        ("SIGTERM while simulating", _signal_case(signal.SIGTERM, "sim", plugins=("Slow",))),
        ("SIGINT during the HDF5 write", _signal_case(signal.SIGINT, "hdf5")),
        ("SIGTERM during the HDF5 write", _signal_case(signal.SIGTERM, "hdf5")),
        ("SIGKILL during the HDF5 write, then a run", _signal_case(signal.SIGKILL, "hdf5")),
        (
            "SIGTERM of sweep --workers 2",
            _signal_case(signal.SIGTERM, "sim", command="sweep", plugins=("Slow",)),
        ),
        (
            "SIGINT of sweep --workers 2",
            _signal_case(signal.SIGINT, "sim", command="sweep", plugins=("Slow",)),
        ),
        (
            "SIGKILL of sweep --workers 2",
            _signal_case(signal.SIGKILL, "sim", command="sweep", plugins=("Slow",)),
        ),
        ("a plug-in's leftover non-daemon thread", _signal_case(None, "end", plugins=("Lingers",))),
    ]


#: The fixed families, by name: each a function giving its cases.
FAMILIES: dict[str, Callable[[], list[Case]]] = {
    "outputs and collisions": outputs_and_collisions_cases,
    "signals": signals_cases,
    "feature pairs": _files_family(feature_pair_cases),
    "recording size and shape": _files_family(recording_cases),
    "hostile plug-ins": _files_family(plugin_cases),
    "silent-wrong checks": _files_family(silent_wrong_cases),
}


def run_family(name: str, root: Path) -> list[tuple[str, str, str]]:
    """Every case of a family, each in a fresh folder under ``root``: (case, outcome, message)."""
    results = []
    for i, (case, fn) in enumerate(FAMILIES[name]()):
        folder = root / f"{name.replace(' ', '_')}{i}"
        folder.mkdir()
        try:
            with contextlib.chdir(folder):
                outcome, message = fn(folder)
        except BaseException as exc:  # the survey itself must go on
            outcome, message = "UNEXPECTED", f"{type(exc).__name__}: {exc}"
        results.append((case, outcome, message))
        shutil.rmtree(folder, ignore_errors=True)
    return results


def print_family(name: str, results: list[tuple[str, str, str]]) -> int:
    """The family's table, by case and outcome; returns its count of UNEXPECTED."""
    outcomes = [RAN, REFUSED, INTERRUPTED, KILLED, ESTIMATOR_FAILED, "UNEXPECTED"]
    print(f"\n{name}: {len(results)} cases\n")
    print("| case | outcome | message |")
    print("|---|---|---|")
    for case, outcome, message in results:
        print(f"| {case} | {outcome} | {message[:140].replace('|', '/')} |")
    totals = Counter(outcome for _, outcome, _ in results)
    print("\n| family | " + " | ".join(outcomes) + " |")
    print("|---" * (len(outcomes) + 1) + "|")
    print(f"| {name} | " + " | ".join(str(totals[o]) for o in outcomes) + " |")
    return totals["UNEXPECTED"]


def main_survey() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--family",
        action="append",
        choices=["scenario mutations", *FAMILIES],
        help="run only these families (default: all)",
    )
    args = parser.parse_args()
    families = args.family or ["scenario mutations", *FAMILIES]
    n_unexpected = 0
    for name in FAMILIES:
        if name in families:
            root = Path(tempfile.mkdtemp(prefix="mrisim-survey-"))
            try:
                n_unexpected += print_family(name, run_family(name, root))
            finally:
                shutil.rmtree(root, ignore_errors=True)
    if "scenario mutations" not in families:
        return 1 if n_unexpected else 0
    rng = random.Random(args.seed)
    table: dict[str, Counter] = defaultdict(Counter)
    unexpected = []
    examples: dict[str, str] = {}
    root = Path(tempfile.mkdtemp(prefix="mrisim-survey-"))
    try:
        for case in range(args.cases):
            kind, raw, detail = mutate(rng)
            folder = root / f"case{case}"
            folder.mkdir()
            outcome, message = classify(folder, raw)
            table[kind][outcome] += 1
            if outcome == "UNEXPECTED" or (outcome.startswith("an estimator") and detail):
                unexpected.append((f"{kind} ({detail})" if detail else kind, message))
            elif message and kind not in examples:
                examples[kind] = message
            shutil.rmtree(folder)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    outcomes = [
        "ran",
        "refused (one line, exit 2)",
        "an estimator failed (one line, exit 1)",
        "UNEXPECTED",
    ]
    print(f"{args.cases} cases (seed {args.seed})\n")
    print("| damage | " + " | ".join(outcomes) + " |")
    print("|---" * (len(outcomes) + 1) + "|")
    for kind in sorted(table):
        if sum(table[kind].values()):
            print(f"| {kind} | " + " | ".join(str(table[kind][o]) for o in outcomes) + " |")
    totals = Counter()
    for c in table.values():
        totals.update(c)
    print("| all | " + " | ".join(str(totals[o]) for o in outcomes) + " |")
    print("\nexample messages:")
    for kind, message in sorted(examples.items()):
        print(f"  {kind}: {message[:160]}")
    if unexpected:
        print("\nUNEXPECTED outcomes, and built-in estimators that failed:")
        for kind, message in unexpected:
            print(f"  {kind}: {message}")
    return 1 if unexpected or n_unexpected else 0


if __name__ == "__main__":
    sys.exit(main_survey())
