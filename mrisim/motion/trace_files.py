"""Recorded traces in mrisim's own CSV: six motion parameters per time.

A trace file has a header row naming :data:`TRACE_COLUMNS` and one row per
sample, as :meth:`mrisim.motion.model.Motion.parameters` gives them;
:func:`write_trace_csv` writes one, :func:`read_trace_csv` reads it back and a
``replay`` component (``format: csv``) replays it.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.errors import MrisimInputError
from mrisim.motion.components import Params, as_times

__all__ = ["TRACE_COLUMNS", "read_trace_csv", "write_trace_csv"]

#: Columns of a recorded trace, in the order of :meth:`Motion.parameters`
#: after the time column.
TRACE_COLUMNS: tuple[str, ...] = ("t_s", "tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg")


def read_trace_csv(path: str | Path, *, where: str = "trace") -> tuple[NDArray[np.float64], Params]:
    """Read a recorded trace.

    Parameters
    ----------
    path : str or Path
        CSV file with a header row naming the :data:`TRACE_COLUMNS` (any order,
        spaces around names allowed, extra columns ignored).
    where : str
        Location prefix for error messages.

    Returns
    -------
    t_s : ndarray, shape (n,)
        Strictly increasing sample times (s), n >= 2.
    params : ndarray, shape (n, 6)
        ``[tx, ty, tz]`` (mm) and ``[rx, ry, rz]`` (degrees).

    Raises
    ------
    MrisimInputError
        Missing file, missing column, a value that is not a finite number
        (naming its line), fewer than two rows, or times not strictly
        increasing.
    """
    path = Path(path)
    if not path.is_file():
        raise MrisimInputError(f"{where}: trace file '{path}' not found")
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:  # a BOM is not a column name
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise MrisimInputError(f"{where}: cannot read trace file '{path}': {exc}") from None
    if not rows:
        raise MrisimInputError(f"{where}: trace file '{path}' is empty; needs a header row")
    header = [name.strip() for name in rows[0]]
    missing = [c for c in TRACE_COLUMNS if c not in header]
    if missing:
        raise MrisimInputError(
            f"{where}: trace file '{path}' lacks column(s) {', '.join(missing)}; "
            f"the header must name {', '.join(TRACE_COLUMNS)}"
        )
    cols = [header.index(c) for c in TRACE_COLUMNS]
    data = []
    for line_no, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        try:
            values = [float(row[c]) for c in cols]
        except (ValueError, IndexError):
            raise MrisimInputError(
                f"{where}: trace file '{path}' line {line_no}: needs a number in each of "
                f"{', '.join(TRACE_COLUMNS)}"
            ) from None
        bad = [TRACE_COLUMNS[k] for k, v in enumerate(values) if not math.isfinite(v)]
        if bad:
            raise MrisimInputError(
                f"{where}: trace file '{path}' line {line_no}: {', '.join(bad)} is not a "
                "finite number (NaN and inf are not allowed)"
            )
        data.append((line_no, values))
    if len(data) < 2:
        raise MrisimInputError(f"{where}: trace file '{path}' needs at least two data rows")
    arr = np.array([v for _, v in data], dtype=np.float64)
    t_s = arr[:, 0]
    steps = np.diff(t_s)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise MrisimInputError(
            f"{where}: trace file '{path}' line {data[k][0]}: t_s={t_s[k]} does not increase "
            f"(previous {t_s[k - 1]}); times must be strictly increasing"
        )
    return t_s, arr[:, 1:].copy()


def write_trace_csv(
    path: str | Path, t_s: ArrayLike, params: ArrayLike, *, decimals: int = 6
) -> None:
    """Write a trace that :func:`read_trace_csv` and ``replay`` read back.

    Parameters
    ----------
    path : str or Path
        Output CSV file.
    t_s : array_like, shape (n,)
        Times (s).
    params : array_like, shape (n, 6)
        ``[tx, ty, tz]`` (mm), ``[rx, ry, rz]`` (degrees), as
        :meth:`Motion.parameters` returns.
    decimals : int
        Digits after the decimal point.
    """
    t = as_times(t_s)
    p = np.asarray(params, dtype=np.float64).reshape(t.size, 6)
    np.savetxt(
        Path(path),
        np.column_stack([t, p]),
        delimiter=",",
        header=",".join(TRACE_COLUMNS),
        comments="",
        fmt=f"%.{decimals}f",
    )
