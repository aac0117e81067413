"""Survey of bad input: hundreds of malformed scenarios through the command line, tabulated.

    python benchmarks/bad_input_survey.py [--cases 300] [--seed 0]

Each case starts from a small valid scenario and breaks it one way: a value
replaced by junk (wrong type, NaN, inf, huge, negative, empty), a key removed or
added, the YAML text damaged (truncated, a byte flipped, a duplicate key,
deep nesting, an alias bomb), or the file re-encoded. Every case is validated
and, when validate accepts it, run (tiny: 16 x 16, 12 spokes). The table counts
the outcomes per kind of damage; the only acceptable ones are "ran" (exit 0,
results written) and "refused" (exit 2, one line, nothing written). Anything
else (a traceback, another exit status, validate and run disagreeing, more than
one line) is listed in full.

``--families NAME ...`` adds hand-written families of cases (``--cases 0`` for
only those): ``feature pairs`` (the pairwise covering array of
``tests/run/test_feature_pairs.py``), ``recording size and shape``,
``hostile plug-ins`` and ``silent-wrong checks``; each is a function in
:data:`FAMILIES` returning its cases, a name and the files of the case's folder.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import importlib.util
import io
import random
import shutil
import sys
import tempfile
from collections import Counter, defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np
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


# --------------------------------------------------------------------------- families

#: One hand-written case: its name and the files of its folder ("scenario.yaml" among them).
Case = tuple[str, dict[str, bytes]]

TINY = {
    "name": "survey",
    "seed": 1,
    "phantom": "acr_slice1",
    "image": {"n": 16, "fov_mm": 250.0},
    "acquisition": {"n_spokes": 40, "tr_ms": 5.0},
    "estimators": ["none"],
}


def _scenario(**changes) -> bytes:
    data = copy.deepcopy(TINY)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key].update(value)
        else:
            data[key] = value
    return yaml.safe_dump(data, sort_keys=False).encode()


def _trace_csv(n: int, rate_hz: float, *, extra: str = "") -> bytes:
    rng = np.random.default_rng(0)
    rows = np.column_stack([np.arange(n) / rate_hz, np.cumsum(rng.normal(0, 1e-3, (n, 6)), 0)])
    buf = io.StringIO()
    buf.write("t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg" + extra + "\n")
    np.savetxt(buf, rows if not extra else np.column_stack([rows, rows[:, 1]]), "%.6f", ",")
    return buf.getvalue().encode()


def _replay(file: str, **keys) -> list[dict]:
    return [{"type": "replay", "file": file, **keys}]


def recording_cases() -> list[Case]:
    """Recordings long and short, in and out of the scan's time, with odd columns."""
    par = io.StringIO()
    np.savetxt(par, np.random.default_rng(1).normal(0, 1e-3, (10**6, 6)), "%.6g")
    rad = b"t,x,y,z,a,b,c\n0,0,0,0,0,0,0\n1,0,0,0,30,0,0\n"
    cols = {"time": "t", "translation": ["x", "y", "z"], "rotation_columns": ["a", "b", "c"]}
    return [
        (
            "1e6 rows at 10 kHz (csv) into 0.2 s",
            {
                "m.csv": _trace_csv(10**6, 1e4),
                "scenario.yaml": _scenario(motion=_replay("m.csv", time_offset_s=50.0)),
            },
        ),
        (
            "1e6 rows (.par, TR 0.1 ms) into 0.2 s",
            {
                "m.par": par.getvalue().encode(),
                "scenario.yaml": _scenario(motion=_replay("m.par", sample_period_s=1e-4)),
            },
        ),
        (
            "2 rows",
            {"m.csv": _trace_csv(2, 10.0), "scenario.yaml": _scenario(motion=_replay("m.csv"))},
        ),
        (
            "1 row",
            {"m.csv": _trace_csv(1, 10.0), "scenario.yaml": _scenario(motion=_replay("m.csv"))},
        ),
        (
            "time_offset_s past the end (warns)",
            {
                "m.csv": _trace_csv(100, 100.0),
                "scenario.yaml": _scenario(motion=_replay("m.csv", time_offset_s=5.0)),
            },
        ),
        (
            "a column twice",
            {
                "m.csv": _trace_csv(100, 100.0, extra=",tx_mm"),
                "scenario.yaml": _scenario(motion=_replay("m.csv")),
            },
        ),
        (
            "radian columns of 30 rad",
            {
                "m.csv": rad,
                "scenario.yaml": _scenario(
                    motion=_replay("m.csv", format="csv", columns={**cols, "angle_unit": "rad"})
                ),
            },
        ),
        (
            "time going back at row 400000 of 1e6",
            {
                "m.csv": _trace_csv(10**6, 1e4).replace(b"\n40.000000,", b"\n39.000000,", 1),
                "scenario.yaml": _scenario(motion=_replay("m.csv")),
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
        "scenario.yaml": _scenario(estimators=["none", kind]),
    }


def plugin_cases() -> list[Case]:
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


def silent_wrong_cases() -> list[Case]:
    """Inputs that ran to a wrong result without a word."""
    line = [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [100.0, 1e-3, 0.0], [150.0, 0.0, 1e-3]]
    return [
        (
            "points collinear within 1e-3 mm",
            {
                "scenario.yaml": _scenario(
                    tracker={"points_mm": line, "vectors": []}, estimators=["static"]
                )
            },
        ),
        (
            "points collinear within 1e-9 mm",
            {
                "scenario.yaml": _scenario(
                    tracker={
                        "points_mm": [[p[0], p[1] * 1e-6, p[2] * 1e-6] for p in line],
                        "vectors": [],
                    },
                    estimators=["static"],
                )
            },
        ),
        ("noise_sigma: 1e300", {"scenario.yaml": _scenario(acquisition={"noise_sigma": 1e300})}),
        ("snr: 1e-300", {"scenario.yaml": _scenario(acquisition={"snr": 1e-300})}),
        (
            "n_spokes: 0100 (read as 100)",
            {"scenario.yaml": _scenario().replace(b"n_spokes: 40", b"n_spokes: 0100")},
        ),
        (
            "hankel window 60 on 40 spokes",
            {"scenario.yaml": _scenario(estimators=[{"kind": "hankel", "params": {"window": 60}}])},
        ),
        (
            "snr with the 3D acr phantom",
            {"scenario.yaml": _scenario(phantom="acr", acquisition={"snr": 20.0})},
        ),
        (
            "a zero-intensity phantom",
            {
                "dark.yaml": b"name: dark\nshapes:\n"
                b"  - {type: disk, radius_mm: 90.0, intensity: 0.0}\n",
                "scenario.yaml": _scenario(phantom="dark.yaml"),
            },
        ),
    ]


def feature_pair_cases() -> list[Case]:
    """The pairwise covering array of tests/run/test_feature_pairs.py, as scenario files."""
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


#: The hand-written families, by name (``--families``).
FAMILIES: dict[str, Callable[[], list[Case]]] = {
    "feature pairs": feature_pair_cases,
    "recording size and shape": recording_cases,
    "hostile plug-ins": plugin_cases,
    "silent-wrong checks": silent_wrong_cases,
}


def run_family(name: str, root: Path, table, unexpected, examples, *, limit: int | None) -> None:
    """Every case of a family through validate and run, counted under the family's name."""
    for i, (case, files) in enumerate(FAMILIES[name]()[:limit]):
        folder = root / f"{name.replace(' ', '_')}{i}"
        folder.mkdir()
        for file, data in files.items():
            if file != "scenario.yaml":
                (folder / file).write_bytes(data)
        outcome, message = classify(folder, files["scenario.yaml"])
        table[name][outcome] += 1
        print(f"  {name}: {case}: {outcome}{': ' + message[:140] if message else ''}", flush=True)
        if outcome == "UNEXPECTED":
            unexpected.append((f"{name}: {case}", message))
        shutil.rmtree(folder)


def main_survey() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--families", nargs="*", default=[], choices=[*FAMILIES, "all"])
    parser.add_argument("--limit", type=int, help="at most this many cases of each family")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    table: dict[str, Counter] = defaultdict(Counter)
    unexpected = []
    examples: dict[str, str] = {}
    root = Path(tempfile.mkdtemp(prefix="mrisim-survey-"))
    families = list(FAMILIES) if "all" in args.families else args.families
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
        for name in families:
            run_family(name, root, table, unexpected, examples, limit=args.limit)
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
    return 1 if unexpected else 0


if __name__ == "__main__":
    sys.exit(main_survey())
