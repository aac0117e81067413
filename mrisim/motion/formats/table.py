"""Reading the text tables that motion files are made of, with one-line errors.

Every motion format here is a text table: whitespace-separated numbers (FSL,
SPM, AFNI, MaxFilter), a delimited table with a header (fMRIPrep, CSV), or a
log with its own line syntax (XPACE). The helpers below read the first two
kinds and turn every problem into a :class:`~mrisim.errors.MrisimInputError`
naming the file and the line.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mrisim.errors import MrisimInputError

__all__ = [
    "read_text_lines",
    "numeric_rows",
    "delimited_rows",
    "columns_of",
    "check_times",
    "check_samples",
    "regular_times",
]


def read_text_lines(path: Path, *, where: str) -> list[str]:
    """The file's lines (UTF-8, BOM and line endings stripped)."""
    path = Path(path)
    if not path.is_file():
        raise MrisimInputError(f"{where}: motion file '{path}' not found")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise MrisimInputError(f"{where}: cannot read motion file '{path}': {exc}") from None
    return text.splitlines()


def _floats(cells: list[str], *, path: Path, line_no: int, where: str) -> list[float]:
    try:
        values = [float(c) for c in cells]
    except ValueError:
        raise MrisimInputError(
            f"{where}: '{path}' line {line_no}: expected numbers, got {' '.join(cells)[:60]!r}"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise MrisimInputError(
            f"{where}: '{path}' line {line_no}: NaN or inf is not allowed in a motion file"
        )
    return values


def numeric_rows(
    path: Path, *, where: str, ncols: tuple[int, ...], skip_prefixes: tuple[str, ...] = ("#",)
) -> tuple[NDArray[np.float64], list[int]]:
    """Whitespace-separated numeric rows, each with one of ``ncols`` columns (all alike).

    Blank lines and lines starting with one of ``skip_prefixes`` are skipped.
    Returns the array and the line number of each row.
    """
    rows, line_nos = [], []
    for line_no, line in enumerate(read_text_lines(path, where=where), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith(skip_prefixes):
            continue
        rows.append(_floats(stripped.split(), path=path, line_no=line_no, where=where))
        line_nos.append(line_no)
    if not rows:
        raise MrisimInputError(f"{where}: '{path}' holds no data rows")
    widths = {len(r) for r in rows}
    if len(widths) != 1 or rows and len(rows[0]) not in ncols:
        k = next(i for i, r in enumerate(rows) if len(r) != len(rows[0]) or len(r) not in ncols)
        want = " or ".join(str(n) for n in ncols)
        raise MrisimInputError(
            f"{where}: '{path}' line {line_nos[k]}: {len(rows[k])} columns; this format has {want}"
        )
    return np.array(rows, dtype=np.float64), line_nos


def delimited_rows(
    path: Path, *, where: str, delimiter: str | None = None
) -> tuple[list[str], list[list[str]], list[int]]:
    """Header names, the data rows as strings and their line numbers.

    ``delimiter`` None: a tab if the header has one, else a comma.
    """
    lines = read_text_lines(path, where=where)
    numbered = [(i, ln) for i, ln in enumerate(lines, start=1) if ln.strip()]
    if not numbered:
        raise MrisimInputError(f"{where}: '{path}' is empty; it needs a header row")
    if delimiter is None:
        delimiter = "\t" if "\t" in numbered[0][1] else ","
    parsed = list(csv.reader([ln for _, ln in numbered], delimiter=delimiter))
    header = [name.strip() for name in parsed[0]]
    return header, [[c.strip() for c in row] for row in parsed[1:]], [i for i, _ in numbered[1:]]


def columns_of(
    header: list[str],
    rows: list[list[str]],
    line_nos: list[int],
    names: list[str],
    *,
    path: Path,
    where: str,
) -> NDArray[np.float64]:
    """The named columns as floats, (n_rows, len(names)); one line for a missing name or value."""
    missing = [c for c in names if c not in header]
    if missing:
        raise MrisimInputError(
            f"{where}: '{path}' lacks column(s) {', '.join(missing)}; it has "
            f"{', '.join(header[:12])}{' ...' if len(header) > 12 else ''}"
        )
    idx = [header.index(c) for c in names]
    out = []
    for row, line_no in zip(rows, line_nos, strict=True):
        if len(row) <= max(idx):
            raise MrisimInputError(
                f"{where}: '{path}' line {line_no}: {len(row)} fields, the header has {len(header)}"
            )
        out.append(_floats([row[i] for i in idx], path=path, line_no=line_no, where=where))
    if not out:
        raise MrisimInputError(f"{where}: '{path}' holds no data rows")
    return np.array(out, dtype=np.float64)


def check_samples(n_rows: int, *, path: Path, where: str) -> None:
    """At least two samples."""
    if n_rows < 2:
        raise MrisimInputError(f"{where}: '{path}' needs at least two samples, has {n_rows}")


def check_times(t_s: NDArray[np.float64], line_nos: list[int], *, path: Path, where: str) -> None:
    """Strictly increasing, finite times."""
    steps = np.diff(t_s)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise MrisimInputError(
            f"{where}: '{path}' line {line_nos[k]}: time {t_s[k]:g} s does not increase "
            f"(previous {t_s[k - 1]:g} s); times must be strictly increasing"
        )


def regular_times(n: int, sample_period_s: float | None, *, fmt: str, where: str) -> NDArray:
    """``i * sample_period_s`` for a format without time stamps; one line if it is missing."""
    if sample_period_s is None:
        raise MrisimInputError(
            f"{where}: a {fmt} file has no time stamps; give sample_period_s "
            "(the fMRI TR, s; mrisim trace: --sample-period-s)"
        )
    if not (math.isfinite(sample_period_s) and sample_period_s > 0):
        raise MrisimInputError(f"{where}: sample_period_s must be > 0, got {sample_period_s}")
    return np.arange(n, dtype=np.float64) * float(sample_period_s)
