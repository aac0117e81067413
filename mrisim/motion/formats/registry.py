"""The motion formats by name, the format guess, and loading a file onto mrisim's axes."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from mrisim.errors import MrisimInputError
from mrisim.motion.formats import (
    afni_1d,
    csv_table,
    fmriprep_tsv,
    fsl_par,
    mne_pos,
    spm_rp,
    xpace_log,
)
from mrisim.motion.formats.csv_table import CsvColumns
from mrisim.motion.formats.recording import Recording, axes_matrix, map_axes
from mrisim.motion.formats.table import read_text_lines

__all__ = ["FormatName", "FormatInfo", "FORMATS", "guess_format", "load_recording"]

FormatName = Literal["fsl_par", "spm_rp", "afni_1d", "fmriprep_tsv", "mne_pos", "xpace_log", "csv"]


@dataclass(frozen=True)
class FormatInfo:
    """One format: its reader, default axis map and what its samples are relative to."""

    reader: Callable[..., Recording]
    summary: str
    device_axes: tuple[str, str, str]
    timed: bool
    #: Whether a replay takes poses relative to the first played sample by default.
    zero_at_start: bool


FORMATS: dict[str, FormatInfo] = {
    "fsl_par": FormatInfo(
        fsl_par.read, "FSL MCFLIRT .par", fsl_par.DEVICE_AXES, timed=False, zero_at_start=True
    ),
    "spm_rp": FormatInfo(
        spm_rp.read, "SPM rp_*.txt", spm_rp.DEVICE_AXES, timed=False, zero_at_start=True
    ),
    "afni_1d": FormatInfo(
        afni_1d.read, "AFNI 3dvolreg 1D", afni_1d.DEVICE_AXES, timed=False, zero_at_start=True
    ),
    "fmriprep_tsv": FormatInfo(
        fmriprep_tsv.read,
        "fMRIPrep confounds TSV",
        fmriprep_tsv.DEVICE_AXES,
        timed=False,
        zero_at_start=True,
    ),
    "mne_pos": FormatInfo(
        mne_pos.read, "MNE/MaxFilter .pos", mne_pos.DEVICE_AXES, timed=True, zero_at_start=True
    ),
    "xpace_log": FormatInfo(
        xpace_log.read, "XPACE tracker log", xpace_log.DEVICE_AXES, timed=True, zero_at_start=True
    ),
    "csv": FormatInfo(
        csv_table.read, "CSV/TSV column map", csv_table.DEVICE_AXES, timed=True, zero_at_start=False
    ),
}


def _first_line(path: Path, *, where: str) -> str:
    """The file's first non-blank line, stripped (read without reading the whole file)."""
    if not path.is_file():
        read_text_lines(path, where=where)  # words the error
    try:
        with path.open(encoding="utf-8-sig") as fh:
            for line in fh:
                if line.strip():
                    return line.strip()
    except (OSError, UnicodeDecodeError):
        read_text_lines(path, where=where)  # words the error
    return ""


def guess_format(path: str | Path, *, where: str = "replay") -> str:
    """The format of ``path`` from its first line and name, where that is unambiguous.

    A libXPACE magic line means ``xpace_log``; a ``Time q1 ...`` header
    ``mne_pos``; a tab-separated header with ``trans_x`` and ``rot_x``
    ``fmriprep_tsv``; a header naming mrisim's columns ``csv``; then by name:
    ``*.par`` ``fsl_par``, ``rp_*.txt`` ``spm_rp``, ``*.1D`` ``afni_1d``,
    ``*.pos`` ``mne_pos``.

    Raises
    ------
    MrisimInputError
        When nothing decides it (give ``format:``).
    """
    path = Path(path)
    first = _first_line(path, where=where)
    if not first:
        raise MrisimInputError(f"{where}: motion file '{path}' is empty")
    header = [c.strip() for c in first.replace("\t", ",").split(",")]
    if first.startswith(xpace_log.MAGIC):
        return "xpace_log"
    if first.split()[:2] == ["Time", "q1"]:
        return "mne_pos"
    if "\t" in first and "trans_x" in header and "rot_x" in header:
        return "fmriprep_tsv"
    if all(c in header for c in ("t_s", "tx_mm", "rx_deg")):
        return "csv"
    name = path.name.lower()
    if name.endswith(".par"):
        return "fsl_par"
    if name.startswith("rp_") and name.endswith(".txt"):
        return "spm_rp"
    if name.endswith(".1d"):
        return "afni_1d"
    if name.endswith(".pos"):
        return "mne_pos"
    raise MrisimInputError(
        f"{where}: cannot tell the format of '{path}' from its name or first line; give "
        f"format: one of {', '.join(FORMATS)}"
    )


def load_recording(
    path: str | Path,
    *,
    format: str | None = None,
    sample_period_s: float | None = None,
    columns: CsvColumns | None = None,
    device_axes: tuple[str, str, str] | list[str] | None = None,
    where: str = "replay",
) -> Recording:
    """Read a motion file and express its head-to-device poses on mrisim's axes.

    Parameters
    ----------
    path : str or Path
        The file.
    format : str, optional
        A key of :data:`FORMATS`; guessed by :func:`guess_format` if None.
    sample_period_s : float, optional
        Time between samples for formats without time stamps (the TR).
    columns : CsvColumns, optional
        The column map of a ``csv`` file.
    device_axes : list of str, optional
        The device axis behind each of mrisim's x, y, z (e.g. ``["-x", "-y",
        "z"]``); the format's default if None.
    where : str
        Location prefix for error messages.
    """
    path = Path(path)
    key = _cache_key(path, format, sample_period_s, columns, device_axes)
    if key is not None and key in _LOADED:
        _LOADED.move_to_end(key)
        return _LOADED[key]
    rec = _load(path, format, sample_period_s, columns, device_axes, where)
    if key is not None:
        _LOADED[key] = rec
        while len(_LOADED) > _CACHE_SIZE:
            _LOADED.popitem(last=False)
    return rec


#: Recordings read in this process, by file (path, size, modification time) and options:
#: a file is parsed once however many times a run (check, then build) or a sweep asks for it.
_LOADED: OrderedDict[tuple, Recording] = OrderedDict()
_CACHE_SIZE = 4


def _cache_key(path: Path, format, sample_period_s, columns, device_axes) -> tuple | None:
    """The cache key of a load, None if the file cannot be stat'ed (the reader words that)."""
    try:
        stat = path.stat()
        resolved = str(path.resolve())
    except OSError:
        return None
    cols = None if columns is None else columns.model_dump_json()
    axes = None if device_axes is None else tuple(device_axes)
    return (resolved, stat.st_size, stat.st_mtime_ns, format, sample_period_s, cols, axes)


def _read_only(rec: Recording) -> Recording:
    """``rec`` with read-only arrays (it is shared by every later load of the file)."""
    rec.t_s.setflags(write=False)
    return rec


def _load(path, format, sample_period_s, columns, device_axes, where: str) -> Recording:
    """:func:`load_recording` without the cache."""
    name = guess_format(path, where=where) if format is None else format
    if name not in FORMATS:
        raise MrisimInputError(f"{where}: unknown format {name!r}; allowed: {', '.join(FORMATS)}")
    if columns is not None and name != "csv":
        raise MrisimInputError(f"{where}: columns: is only for format csv, not {name}")
    info = FORMATS[name]
    kwargs = {"columns": columns} if name == "csv" else {}
    rec = info.reader(path, sample_period_s=sample_period_s, where=where, **kwargs)
    axes = info.device_axes if device_axes is None else device_axes
    return _read_only(map_axes(rec, axes_matrix(axes, where=f"{where}.device_axes")))
