"""Parameter sweeps: a grid of scenario overrides, run in parallel, one table.

A sweep file is YAML::

    name: paper_fig2_seeds
    scenario: paper_fig2.yaml          # base scenario, relative to this file
    output: ../results/paper_fig2_seeds/seeds.csv   # relative to this file
    grid:                              # every combination is one point
      seed: {range: [0, 20]}           # a list, or {range|linspace|logspace: [...]}
      tracker.sigma_mm: [0.05, 0.1]
      estimators.hankel.params.window: [10, 30]

A key is a dotted path into the scenario; ``estimators.LABEL`` picks the
estimator with that label. Each point is validated before any is run, so a bad
grid fails at once with one line. Points run in local worker processes by
default, or on a running dask.distributed cluster (``scheduler=ADDRESS``).

The table has one row per point and estimator: the grid keys, the estimator,
its metrics (:data:`~mrisim.run.metrics.METRIC_COLUMNS`), ``error`` (empty, or
why the estimator or the point failed) and ``point_hash``, a hash of the
fully resolved point (its scenario with every default, the contents of the
files it reads, the mrisim version). Rows are appended as points finish, one
point's rows in one write. A rerun keeps the rows of points whose hash still
matches and runs the rest: a changed base scenario, trace file or mrisim
version reruns the points it changes; a failed point is run again; a torn or
malformed row (an interrupted write) is dropped and its point rerun. Rows of
points not in the current grid are kept. A table mrisim did not write (other
columns) is never touched.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import json
import os
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any

import yaml
from pydantic import Field

from mrisim import __version__
from mrisim.config import GridValues, Label, StrictModel, load_yaml, validate_model
from mrisim.errors import MrisimInputError
from mrisim.estimators.registry import label_of
from mrisim.experiments.parallel import parallel_map
from mrisim.output import check_writable_file
from mrisim.run.builder import check_scenario, run_scenario
from mrisim.run.metrics import HYBRID_COLUMNS, METRIC_COLUMNS
from mrisim.scenario import Scenario, parse_scenario

__all__ = [
    "SweepSpec",
    "SweepOutcome",
    "load_sweep",
    "grid_points",
    "apply_override",
    "point_hash",
    "read_table",
    "run_sweep",
    "TABLE_COLUMNS",
    "HYBRID_TABLE_COLUMNS",
    "NOISE_FLOOR_COLUMN",
    "table_columns",
]

#: Columns of a sweep table after the grid keys.
TABLE_COLUMNS = ("estimator", *METRIC_COLUMNS, "error", "point_hash")

#: Columns a sweep table gains when its scenarios have a retrospective pass.
HYBRID_TABLE_COLUMNS = HYBRID_COLUMNS

#: Column a sweep table gains when its scenarios have thermal noise: the run's noise floor.
NOISE_FLOOR_COLUMN = "noise_floor_nrmse"


def table_columns(scenarios: Iterable[Any]) -> tuple[str, ...]:
    """The table's columns after the grid keys: :data:`TABLE_COLUMNS`, with the hybrid and
    noise-floor columns before ``error`` if any scenario has them."""
    scenarios = list(scenarios)
    cols = list(TABLE_COLUMNS[:-2])
    if any(s.retrospective.enabled for s in scenarios):
        cols += HYBRID_TABLE_COLUMNS
    if any(s.acquisition.has_noise for s in scenarios):
        cols.append(NOISE_FLOOR_COLUMN)
    return (*cols, *TABLE_COLUMNS[-2:])


class SweepSpec(StrictModel):
    """A validated sweep file."""

    name: Label = Field("sweep")
    scenario: str = Field(description="base scenario YAML, relative to the sweep file")
    output: str | None = Field(None, description="CSV table; default results/NAME/sweep.csv")
    grid: dict[str, GridValues] = Field(min_length=1, description="dotted key -> values")
    base_dir: Path | None = Field(None, exclude=True)

    def output_path(self) -> Path:
        """Where the table goes."""
        if self.output is None:
            return Path("results") / self.name / "sweep.csv"
        return (self.base_dir or Path.cwd()) / self.output


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (one-line :class:`MrisimInputError` on failure)."""
    path = Path(path)
    data = load_yaml(path, what="sweep")
    return validate_model(
        SweepSpec, data, source=str(path), what="sweep", extra={"base_dir": path.resolve().parent}
    )


def grid_points(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid, in a fixed order (the last key fastest)."""
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True)) for combo in product(*grid.values())]


def apply_override(data: dict[str, Any], key: str, value: Any) -> None:
    """Set a dotted ``key`` in a scenario mapping, in place.

    ``estimators.LABEL`` selects the estimator whose ``name`` (or kind) is
    LABEL; a bare-string estimator entry is expanded to a mapping first.

    Raises
    ------
    KeyError
        If an intermediate key does not exist (the message says which).
    """
    parts = key.split(".")
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            node = _estimator_entry(node, part, ".".join(parts[: depth + 1]))
        else:
            if part not in node:
                node[part] = {}
            node = node[part]
    last = parts[-1]
    if isinstance(node, list):
        raise KeyError(f"{key}: cannot replace a whole list entry")
    node[last] = value


def _estimator_entry(entries: list[Any], label: str, where: str) -> dict[str, Any]:
    for i, entry in enumerate(entries):
        spec = {"kind": entry} if isinstance(entry, str) else entry
        if label_of(str(spec.get("kind", spec.get("estimator", ""))), spec.get("name")) == label:
            entries[i] = spec
            spec.setdefault("params", {})
            return spec
    raise KeyError(f"{where}: no estimator labelled {label!r}")


def _scenario_for(spec: SweepSpec, base: dict[str, Any], point: dict[str, Any]):  # noqa: ANN202
    source = f"{spec.base_dir / spec.scenario if spec.base_dir else spec.scenario}"
    data = copy.deepcopy(base)
    for key, value in point.items():
        try:
            apply_override(data, key, value)
        except KeyError as exc:
            raise MrisimInputError(f"sweep grid: {exc.args[0]}") from None
    where = f"{source} with " + ", ".join(f"{k}={v}" for k, v in point.items())
    return parse_scenario(data, source=where, base_dir=Path(source).resolve().parent)


def point_hash(scenario: Scenario) -> str:
    """16 hex digits identifying a fully resolved point: what its results depend on.

    The resolved scenario (every default filled in), the bytes of every file it
    reads (phantom, traces) and the mrisim version.
    """
    files = {
        name: hashlib.sha256(Path(path).read_bytes()).hexdigest()
        for name, path in scenario.input_files().items()
    }
    text = json.dumps(
        {"mrisim": __version__, "scenario": scenario.model_dump(mode="json"), "files": files},
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _run_point(
    scenario_data: dict[str, Any], base_dir: str, source: str, point: dict, digest: str
) -> list[dict]:
    """Worker: one grid point -> one row per estimator; a failure is a row, not an exception."""
    blank = dict.fromkeys(METRIC_COLUMNS, "")
    try:
        scenario = parse_scenario(scenario_data, source=source, base_dir=Path(base_dir))
        run = run_scenario(scenario, progress=False)
    except Exception as exc:  # this point costs only itself
        message = " ".join(f"point {point} failed: {type(exc).__name__}: {exc}".split())
        return [{**point, "estimator": "", **blank, "error": message, "point_hash": digest}]
    floor = {} if run.noise_floor is None else {NOISE_FLOOR_COLUMN: run.noise_floor.nrmse}
    rows = []
    for spec in scenario.estimators:
        if spec.label in run.estimators:
            metrics, error = run.estimators[spec.label].metrics.to_row(), ""
        else:
            metrics, error = blank, run.failures[spec.label].message
        rows.append(
            {
                **point,
                "estimator": spec.label,
                **metrics,
                **floor,
                "error": error,
                "point_hash": digest,
            }
        )
    return rows


@dataclass(frozen=True)
class TableState:
    """What an existing table holds (see :func:`read_table`).

    Attributes
    ----------
    rows : list of dict
        Well-formed rows, as text, in file order.
    dropped : int
        Torn or malformed lines that were left out.
    """

    rows: list[dict[str, str]] = field(default_factory=list)
    dropped: int = 0
    has_header: bool = False


def _row_ok(row: dict[str, str | None], columns: list[str]) -> bool:
    if len(row) != len(columns) or None in row.values() or None in row:
        return False
    digest = row["point_hash"] or ""
    if len(digest) != 16 or any(c not in "0123456789abcdef" for c in digest):
        return False
    if row["error"]:
        return True
    try:
        values = [float(row[c]) for c in METRIC_COLUMNS]  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False
    return all(v == v for v in values)  # no NaN


def read_table(path: Path, keys: list[str], columns: tuple[str, ...] = TABLE_COLUMNS) -> TableState:
    """The well-formed rows of an existing sweep table (none if it does not exist).

    A last line without its newline (an interrupted write) and any row whose
    fields do not parse are dropped; an empty file, or one holding a torn
    header, is an empty table.

    Raises
    ------
    MrisimInputError
        The file is not a sweep table with these columns (mrisim leaves it alone).
    """
    if not path.exists():
        return TableState()
    columns = [*keys, *columns]
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MrisimInputError(f"{path}: cannot read the existing table ({exc})") from None
    header_line = _csv_text([], columns, header=True)
    if "\n" not in text and header_line.startswith(text):  # mrisim's own header, torn
        return TableState(dropped=int(bool(text)), has_header=False)
    lines = text.split("\n")
    header = next(csv.reader([lines[0]])) if lines and lines[0] else []
    if header != columns:
        raise MrisimInputError(
            f"{path}: exists and is not this sweep's table (its columns differ); "
            "move it away or choose another --out"
        )
    complete = lines[1:-1]  # the text after the last newline is torn (or empty)
    dropped = int(bool(lines[-1].strip())) if len(lines) > 1 else 0
    rows = []
    for record in csv.DictReader(io.StringIO("\n".join(complete)), fieldnames=columns):
        if _row_ok(record, columns):
            rows.append(record)
        else:
            dropped += 1
    return TableState(rows, dropped, has_header=True)


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    path : Path
        The table.
    n_run, n_skipped : int
        Points run now and points found done already.
    failures : list of str
        One line per failed point or estimator (recorded in the table's
        ``error`` column; they are run again next time).
    """

    path: Path
    n_run: int
    n_skipped: int
    failures: list[str] = field(default_factory=list)


def _cell(value: Any) -> str:
    """A grid value as a YAML scalar, so that it reads back as the same value."""
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()


def _csv_text(rows: list[dict[str, Any]], columns: list[str], *, header: bool) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    if header:
        writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _rewrite(path: Path, rows: list[dict[str, str]], columns: list[str]) -> None:
    """Replace the table with ``rows`` atomically (the kept rows of a rerun)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(_csv_text(rows, columns, header=True))
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def run_sweep(
    spec: SweepSpec,
    *,
    out: str | Path | None = None,
    fresh: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> SweepOutcome:
    """Run every grid point the table does not hold a current result for.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    out : path, optional
        The table; default the file's ``output`` (``results/NAME/sweep.csv``).
    fresh : bool
        Rerun every point (the table, if it is this sweep's, is replaced).
    scheduler, workers, progress
        As :func:`mrisim.experiments.parallel.parallel_map`.

    Raises
    ------
    MrisimInputError
        A bad grid (every point is validated first), a table mrisim did not
        write, or a table it cannot write; nothing is run.
    """
    base_path = (spec.base_dir or Path.cwd()) / spec.scenario
    if not base_path.is_file():
        raise MrisimInputError(f"sweep {spec.name}: scenario: {base_path} not found")
    base = load_yaml(base_path, what="scenario")
    points = grid_points(spec.grid)
    scenarios = [_scenario_for(spec, base, p) for p in points]  # validate all first
    for scenario in scenarios:  # ... with every check a run makes before simulating
        check_scenario(scenario)
    keys = list(spec.grid)
    columns = [*keys, *table_columns(scenarios)]
    where = "--out" if out is not None else f"sweep {spec.name}: output"
    path = check_writable_file(Path(out) if out is not None else spec.output_path(), where=where)
    state = read_table(path, keys, tuple(columns[len(keys) :]))
    digests = [point_hash(s) for s in scenarios]
    wanted = {tuple(_cell(p[k]) for k in keys): d for p, d in zip(points, digests, strict=True)}
    rows_by_hash: dict[str, list[dict[str, str]]] = {}
    for row in state.rows:
        rows_by_hash.setdefault(row["point_hash"], []).append(row)
    expected = {
        d: {e.label for e in sc.estimators} for d, sc in zip(digests, scenarios, strict=True)
    }
    done = {
        d
        for d, rows in rows_by_hash.items()
        if d in expected
        and not any(r["error"] for r in rows)
        and sorted(r["estimator"] for r in rows) == sorted(expected[d])
    }
    if fresh:
        done = set()
    kept = [
        r for r in state.rows if r["point_hash"] in done or tuple(r[k] for k in keys) not in wanted
    ]
    todo = [
        (i, (s.model_dump(mode="json"), str(s.base_dir), s.source, p, d))
        for i, (p, s, d) in enumerate(zip(points, scenarios, digests, strict=True))
        if d not in done
    ]
    if len(kept) != len(state.rows) or state.dropped or not state.has_header:
        _rewrite(path, kept, columns)
    failures: list[str] = []
    with path.open("a", encoding="utf-8", newline="") as f:
        results = parallel_map(
            _run_point,
            todo,
            scheduler=scheduler,
            workers=workers,
            progress=progress,
            desc=spec.name,
        )
        for _, rows in results:
            for row in rows:
                for k in keys:
                    row[k] = _cell(row[k])
                if row["error"]:
                    failures.append(row["error"])
            f.write(_csv_text(rows, columns, header=False))  # one point, one write
            f.flush()
    return SweepOutcome(path, len(todo), len(points) - len(todo), failures)
