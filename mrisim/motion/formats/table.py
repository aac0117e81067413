"""Reading the text tables that motion files are made of, with one-line errors.

Every motion format here is a text table: whitespace-separated numbers (FSL,
SPM, AFNI, MaxFilter), a delimited table with a header (fMRIPrep, CSV), or a
log with its own line syntax (XPACE). The helpers below read the first two
kinds and turn every problem into a :class:`~mrisim.errors.MrisimInputError`
naming the file and the line.

A file of more than :data:`FAST_BYTES` is read by pandas' C parser in one
call (:func:`fast_numeric_rows`, :func:`fast_columns`), which gives the same
numbers as Python's ``float`` for every valid file; any file it does not
read cleanly (a bad cell, a ragged row, a comment inside the data, a
non-finite number) is read again line by line, so the error names its line
exactly as for a small file.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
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
    "FAST_BYTES",
    "LineNumbers",
    "fast_numeric_rows",
    "fast_columns",
    "check_unique_columns",
    "named_columns",
]

#: Files larger than this (bytes) are parsed in one vectorised call.
FAST_BYTES = 256 * 1024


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
    fast = fast_numeric_rows(path, ncols=ncols, skip_prefixes=skip_prefixes)
    if fast is not None:
        return fast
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


def check_unique_columns(
    header: list[str], names: Sequence[str], *, path: Path, where: str
) -> None:
    """One line if a column the reader uses appears more than once in the header."""
    for name in dict.fromkeys(names):
        places = [i + 1 for i, h in enumerate(header) if h == name]
        if len(places) > 1:
            raise MrisimInputError(
                f"{where}: '{path}' names column {name!r} {len(places)} times (columns "
                f"{', '.join(map(str, places))}); each column it reads must appear once"
            )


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
    check_unique_columns(header, names, path=path, where=where)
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


class LineNumbers(Sequence[int]):
    """The file line of each data row, found only when a message needs one.

    The vectorised readers do not split the file into lines; an error after
    parsing (a time that does not increase, a bad quaternion) asks for the
    line of one row, and only then are the lines counted.
    """

    def __init__(self, path: Path, *, skip_prefixes: tuple[str, ...], skip_first: bool) -> None:
        self._path = Path(path)
        self._skip = skip_prefixes
        self._skip_first = skip_first
        self._lines: list[int] | None = None

    def _all(self) -> list[int]:
        if self._lines is None:
            numbered = [
                i
                for i, ln in enumerate(
                    self._path.read_text(encoding="utf-8-sig").splitlines(), start=1
                )
                if ln.strip() and not (self._skip and ln.strip().startswith(self._skip))
            ]
            self._lines = numbered[1:] if self._skip_first else numbered
        return self._lines

    def __len__(self) -> int:
        return len(self._all())

    def __getitem__(self, k):  # noqa: ANN001 - int or slice, as a list
        return self._all()[k]


def _large_text(path: Path) -> str | None:
    """The file's text if it is a readable file larger than :data:`FAST_BYTES`, else None."""
    try:
        if Path(path).stat().st_size <= FAST_BYTES:
            return None
        return Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError):
        return None  # the line-by-line reader words the error


def _parse(source: str | Path, **options) -> np.ndarray | None:
    """A text, or a file, as a float array by pandas' C parser; None if any cell is not a
    finite number (or the parser fails)."""
    import pandas as pd  # slow to import; only large files need it

    if isinstance(source, str):
        source = io.StringIO(source)
    try:
        frame = pd.read_csv(source, header=None, dtype=np.float64, engine="c", **options)
    except (ValueError, OSError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return None
    data = frame.to_numpy(dtype=np.float64)
    if data.ndim != 2 or data.shape[0] == 0 or not np.all(np.isfinite(data)):
        return None
    return data


def fast_numeric_rows(
    path: Path, *, ncols: tuple[int, ...], skip_prefixes: tuple[str, ...]
) -> tuple[NDArray[np.float64], LineNumbers] | None:
    """What :func:`numeric_rows` returns, in one vectorised parse; None: read line by line.

    Lines starting with a skipped prefix are allowed only before the first
    data row (a header); anything else goes to the line-by-line reader.
    """
    text = _large_text(path)
    if text is None:
        return None
    start = 0
    while start < len(text):
        end = text.find("\n", start)
        end = len(text) if end < 0 else end
        line = text[start:end].strip()
        if line and not line.startswith(skip_prefixes):
            break
        start = end + 1
    body = text[start:]
    if any(prefix in body for prefix in skip_prefixes):
        return None
    data = _parse(body, sep=r"\s+", quoting=csv.QUOTE_NONE)
    if data is None or data.shape[1] not in ncols:
        return None
    return data, LineNumbers(path, skip_prefixes=skip_prefixes, skip_first=False)


def fast_columns(
    path: Path, names: list[str], *, delimiter: str | None, where: str
) -> tuple[NDArray[np.float64], LineNumbers] | None:
    """What :func:`columns_of` returns for a delimited file, in one parse; None: line by line.

    Only the header is read here; pandas reads the rest of the file itself.
    """
    found = _large_header(path)
    if found is None:
        return None
    header_line, n_before = found
    if delimiter is None:
        delimiter = "\t" if "\t" in header_line else ","
    header = [name.strip() for name in next(csv.reader([header_line], delimiter=delimiter))]
    if any(c not in header for c in names):
        return None
    check_unique_columns(header, names, path=path, where=where)
    idx = [header.index(c) for c in names]
    order = sorted(set(idx))
    data = _parse(
        Path(path),
        sep=delimiter,
        skipinitialspace=True,
        usecols=order,
        skiprows=n_before,
        encoding="utf-8-sig",
    )
    if data is None or data.shape[1] != len(order):
        return None
    data = data[:, [order.index(i) for i in idx]]
    return np.ascontiguousarray(data), LineNumbers(path, skip_prefixes=(), skip_first=True)


def _large_header(path: Path) -> tuple[str, int] | None:
    """The first non-blank line of a file larger than :data:`FAST_BYTES` and the number of
    lines up to and including it; None for a small or unreadable file."""
    try:
        if Path(path).stat().st_size <= FAST_BYTES:
            return None
        with Path(path).open(encoding="utf-8-sig") as fh:
            for count, line in enumerate(fh, start=1):
                if line.strip():
                    return line.rstrip("\r\n"), count
    except (OSError, UnicodeDecodeError):
        return None  # the line-by-line reader words the error
    return None


def named_columns(
    path: Path, names: list[str], *, delimiter: str | None, where: str
) -> tuple[NDArray[np.float64], Sequence[int]]:
    """The named columns of a delimited file with a header, and each row's line number.

    One vectorised parse for a large file (:func:`fast_columns`), else
    :func:`delimited_rows` and :func:`columns_of`.
    """
    fast = fast_columns(path, names, delimiter=delimiter, where=where)
    if fast is not None:
        return fast
    header, rows, line_nos = delimited_rows(path, where=where, delimiter=delimiter)
    return columns_of(header, rows, line_nos, names, path=path, where=where), line_nos
