"""Running a sweep: its points through the one runner into one resumable table.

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
points not in the current grid are kept. A point is one set of grid values: a
value repeated in the grid is one point, and a row repeated in the table (two
processes before the lock) is kept once. An estimator whose metrics are not
finite (an empty image, a zero gold standard) is done: its row holds the
values and, in ``error``, :data:`NOT_FINITE` with the reason; it is not rerun.

The table is mrisim's by its record (:func:`mrisim.output.record_file`), not by
its header: a file mrisim did not write is never touched, whatever its
columns (:func:`mrisim.output.check_output_file`). One process at a time
writes a table (:func:`mrisim.output.output_lock`); a second is refused in one
line before it runs anything.
"""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
import time
from collections.abc import Generator, Hashable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import yaml

from mrisim.config import load_yaml
from mrisim.errors import MrisimInputError
from mrisim.experiments.deprecation import warn_deprecated
from mrisim.experiments.points import PointResult, run_point
from mrisim.experiments.runner import Batch, Results, RunContext, run_experiment
from mrisim.experiments.sweep.spec import (
    SweepSpec,
    grid_points,
    load_sweep,
    point_hash,
    point_scenario,
)
from mrisim.output import check_output_file, output_lock, record_file
from mrisim.run.builder import check_scenario
from mrisim.run.metrics import HYBRID_COLUMNS, METRIC_COLUMNS

__all__ = [
    "SweepOutcome",
    "SweepExperiment",
    "SweepRow",
    "point_rows",
    "read_table",
    "run_sweep",
    "TABLE_COLUMNS",
    "HYBRID_TABLE_COLUMNS",
    "NOISE_FLOOR_COLUMN",
    "NOT_FINITE",
    "table_columns",
]

#: How the ``error`` column of a done row with non-finite metrics begins (not a failure).
NOT_FINITE = "metrics not finite"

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


@dataclass(frozen=True)
class SweepRow:
    """One row of a sweep table: a point's grid values, one estimator's metrics, its hash.

    Attributes
    ----------
    point : dict
        Grid key -> value of the point.
    estimator : str
        The estimator's label ("" when the whole point failed).
    metrics : dict
        Metric column -> value; empty when the estimator or the point failed.
    noise_floor_nrmse : float or None
        The run's noise floor, if its scenario has thermal noise.
    error : str
        Why the estimator or the point failed ("" when it ran).
    point_hash : str
        :func:`point_hash` of the point.
    """

    point: dict[str, Any]
    estimator: str
    metrics: dict[str, float]
    noise_floor_nrmse: float | None
    error: str
    point_hash: str

    def cells(self, keys: Sequence[str]) -> dict[str, Any]:
        """The row as the table's cells (grid values as YAML scalars)."""
        floor = (
            {} if self.noise_floor_nrmse is None else {NOISE_FLOOR_COLUMN: self.noise_floor_nrmse}
        )
        return {
            **{k: _cell(self.point[k]) for k in keys},
            "estimator": self.estimator,
            **(self.metrics or dict.fromkeys(METRIC_COLUMNS, "")),
            **floor,
            "error": self.error,
            "point_hash": self.point_hash,
        }


def point_rows(point: dict[str, Any], digest: str, result: PointResult) -> list[SweepRow]:
    """One point's rows: one per estimator, or one saying why the point failed."""
    if result.error:
        message = " ".join(f"point {point} failed: {result.error}".split())
        return [SweepRow(point, "", {}, None, message, digest)]
    rows = []
    for label in result.labels:
        metrics = result.metrics.get(label, {})
        error = "" if label in result.metrics else result.failures[label]
        rows.append(
            SweepRow(
                point,
                label,
                metrics,
                result.noise_floor_nrmse,
                error or _not_finite(metrics),
                digest,
            )
        )
    return rows


def _not_finite(metrics: dict[str, Any]) -> str:
    """ "" if every metric is a finite number, else :data:`NOT_FINITE` and which ones are not."""
    bad = [
        f"{name} {value}"
        for name, value in metrics.items()
        if not (isinstance(value, int | float) and math.isfinite(value))
    ]
    if not bad:
        return ""
    return f"{NOT_FINITE} ({', '.join(bad)}): recorded as done, not rerun"


def _failed(row: dict[str, str]) -> bool:
    """Whether a table row records a failure (to run again), not a done point."""
    return bool(row["error"]) and not row["error"].startswith(NOT_FINITE)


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
    not_finite : list of str
        One line per estimator of a point run now whose metrics are not
        finite (done: recorded with the reason, not run again).
    """

    path: Path
    n_run: int
    n_skipped: int
    failures: list[str] = field(default_factory=list)
    not_finite: list[str] = field(default_factory=list)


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


def _names_the_table(out: Path) -> bool:
    """Whether ``--out`` names the table itself (the old spelling), not its folder."""
    return out.suffix.lower() == ".csv" and not out.is_dir()


class SweepExperiment:
    """A sweep as :func:`~mrisim.experiments.runner.run_experiment` runs it.

    Its table is written into the output folder as points finish (one point,
    one write) and kept between runs: a rerun runs only the points the table
    does not hold a current result for (see the module docstring).
    """

    kind: ClassVar[str] = "sweep"
    atomic: ClassVar[bool] = False

    def __init__(self, spec: SweepSpec, *, fresh: bool = False):
        self.spec = spec
        self.fresh = fresh
        self.table: Path | None = None
        self.outcome: SweepOutcome | None = None
        base_path = (spec.base_dir or Path.cwd()) / spec.scenario
        if not base_path.is_file():
            raise MrisimInputError(f"sweep {spec.name}: scenario: {base_path} not found")
        base = load_yaml(base_path, what="scenario")
        self.points = grid_points(spec.grid)
        self.scenarios = [point_scenario(spec, base, p) for p in self.points]  # validate all first
        for scenario in self.scenarios:  # ... with every check a run makes before simulating
            check_scenario(scenario)
        self.keys = list(spec.grid)
        self.columns = [*self.keys, *table_columns(self.scenarios)]
        self.failures: list[str] = []
        self.not_finite: list[str] = []
        self.n_todo = 0

    @classmethod
    def load(cls, source: str | Path | SweepSpec, **options: Any) -> SweepExperiment:
        """The sweep of a file (or of a loaded spec), every point validated."""
        spec = source if isinstance(source, SweepSpec) else load_sweep(source)
        return cls(spec, **options)

    @property
    def name(self) -> str:
        """The sweep's name."""
        return self.spec.name

    def output(self, out: Path | None) -> tuple[Path, str]:
        """``--out DIR``, else the folder of the file's ``output`` (``mrisim-runs/NAME``).

        The table goes inside the folder under the file name of the sweep's
        ``output`` (default ``sweep.csv``). An ``out`` ending in ``.csv`` is the
        table itself: the old spelling, accepted for one release with a
        one-line deprecation message.
        """
        name = self.spec.output_path().name
        if out is not None and _names_the_table(out):
            warn_deprecated(
                "--out", f"the table {out}", f"its folder, --out {out.parent} (table {name})"
            )
            self.table = out
            return out.parent, "--out"
        if out is None:
            return self.spec.output_path().parent, f"sweep {self.spec.name}: output"
        return out, "--out"

    def check_output(self, ctx: RunContext) -> None:
        """The table: new or mrisim's (by its record), a ``.csv``, not an input; this sweep's."""
        if self.table is None:
            self.table = ctx.out / self.spec.output_path().name
        self.table = check_output_file(
            self.table, where=ctx.where, suffixes=(".csv",), inputs=self.inputs, make_folder=True
        )
        self.state = self._read()

    @property
    def inputs(self) -> list[Path]:
        """The files the sweep reads (its base scenario, the files its points read)."""
        files = {(self.spec.base_dir or Path.cwd()) / self.spec.scenario}
        for scenario in self.scenarios:
            files.update(Path(p) for p in scenario.input_files().values())
        return sorted(files)

    def _read(self) -> TableState:
        assert self.table is not None
        return read_table(self.table, self.keys, tuple(self.columns[len(self.keys) :]))

    def batches(self, ctx: RunContext) -> Generator[Batch, Results, None]:
        """The points the table lacks, appended to it as they finish (the table locked)."""
        assert self.table is not None
        with output_lock(self.table, where=ctx.where):
            yield from self._batches()

    def _batches(self) -> Generator[Batch, Results, None]:
        assert self.table is not None
        keys = self.keys
        state = self._read()  # again, now that no other process writes it
        digests = [point_hash(s) for s in self.scenarios]
        wanted = {
            tuple(_cell(p[k]) for k in keys): d for p, d in zip(self.points, digests, strict=True)
        }
        rows_by_hash: dict[str, list[dict[str, str]]] = {}
        for row in state.rows:
            rows_by_hash.setdefault(row["point_hash"], []).append(row)
        expected = {
            d: {e.label for e in sc.estimators}
            for d, sc in zip(digests, self.scenarios, strict=True)
        }
        done = {
            d
            for d, rows in rows_by_hash.items()
            if d in expected
            and not any(_failed(r) for r in rows)
            and {r["estimator"] for r in rows} == expected[d]
        }
        if self.fresh:
            done = set()
        kept, seen = [], set()
        for r in state.rows:
            identity = (r["point_hash"], r["estimator"], *(r[k] for k in keys))
            if identity in seen:
                continue  # the same point's row twice: one point, one row
            if r["point_hash"] in done or tuple(r[k] for k in keys) not in wanted:
                kept.append(r)
                seen.add(identity)
        todo = [
            (i, (s.model_dump(mode="json"), str(s.base_dir), s.source))
            for i, (s, d) in enumerate(zip(self.scenarios, digests, strict=True))
            if d not in done
        ]
        self.n_todo = len(todo)
        record_file(self.table)  # before its first line: an interrupted table is still mrisim's
        if len(kept) != len(state.rows) or state.dropped or not state.has_header:
            _rewrite(self.table, kept, self.columns)

        def append(index: Hashable, result: PointResult) -> None:
            i = int(index)  # type: ignore[call-overload]
            rows = [r.cells(keys) for r in point_rows(self.points[i], digests[i], result)]
            self.failures += [r["error"] for r in rows if _failed(r)]
            self.not_finite += [
                f"point {self.points[i]}, {r['estimator']}: {r['error']}"
                for r in rows
                if r["error"] and not _failed(r)
            ]
            assert self.table is not None
            with self.table.open("a", encoding="utf-8", newline="") as f:
                f.write(_csv_text(rows, self.columns, header=False))  # one point, one write

        yield Batch(run_point, todo, self.spec.name, on_result=append)

    def rows(self) -> list[SweepRow]:
        """Nothing more: the rows were appended as their points finished."""
        return []

    def write(self, folder: Path, rows: Sequence[Any], ctx: RunContext) -> SweepOutcome:
        """What was run (the table is complete already)."""
        assert self.table is not None
        n_points = len(self.points)
        return SweepOutcome(
            self.table, self.n_todo, n_points - self.n_todo, self.failures, self.not_finite
        )

    def closing_line(self, rows: Sequence[Any], result: SweepOutcome, ctx: RunContext) -> str:
        """Points run, skipped and failed."""
        not_finite = f", {len(result.not_finite)} with metrics not finite" * bool(result.not_finite)
        return (
            f"{result.n_run} points run, {result.n_skipped} already done, "
            f"{len(result.failures)} failed{not_finite} ({ctx.where_run(result.n_run)})"
        )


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
        The output folder; the table goes inside it under the file name of the
        sweep's ``output`` (default ``sweep.csv``). Default the folder of
        ``output`` (``mrisim-runs/NAME``). A path ending in ``.csv`` is the table
        itself (deprecated).
    fresh : bool
        Rerun every point (the table, if it is this sweep's, is replaced).
    scheduler, workers, progress
        As :func:`mrisim.experiments.runner.run_experiment`.

    Raises
    ------
    MrisimInputError
        A bad grid (every point is validated first), a table mrisim did not
        write, or a table it cannot write; nothing is run.
    """
    t_start = time.perf_counter()
    experiment = SweepExperiment.load(spec, fresh=fresh)
    return run_experiment(
        experiment,
        out=out,
        scheduler=scheduler,
        workers=workers,
        progress=progress,
        t_start=t_start,
    )
