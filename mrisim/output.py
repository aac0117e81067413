"""Where mrisim may write: output folders and tables, and what it may replace.

The rule, checked before any simulation starts and again just before a
folder is replaced:

- an output folder may be new, empty, or an earlier mrisim output folder,
  recognised by the marker file :data:`MARKER` that mrisim writes into every
  folder it creates; such a folder is replaced atomically (the new folder
  appears complete, or the old one stays as it was);
- anything else is refused with one line and nothing touched: a folder that
  holds files mrisim did not write (the marker lists what it wrote, so a file
  a user added to a results folder also protects it), the current folder or
  any folder above it, a file, a symbolic link, a folder mrisim cannot write in.

Folders and files get the user's normal permissions (the umask), not the
private mode of a temporary folder.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from mrisim import __version__
from mrisim.errors import MrisimInputError

__all__ = [
    "MARKER",
    "RESULTS_DIR",
    "RUNS_DIR",
    "check_output_dir",
    "check_writable_file",
    "atomic_output_dir",
    "run_output_dir",
    "study_output_dir",
    "record_file",
]

#: The file that marks a folder as mrisim's output and lists what mrisim wrote there.
MARKER = ".mrisim-output.json"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _written_files(folder: Path) -> list[str]:
    """Every file below ``folder``, relative, sorted (the marker's list)."""
    return sorted(
        str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() and p.name != MARKER
    )


def _foreign_entries(folder: Path) -> list[str]:
    """What ``folder`` holds that the marker does not list (everything, without a marker)."""
    entries = sorted(
        str(p.relative_to(folder)) for p in folder.rglob("*") if not p.is_dir() or p.is_symlink()
    )
    marker = folder / MARKER
    try:
        listed = set(json.loads(marker.read_text(encoding="utf-8"))["files"])
    except (OSError, ValueError, KeyError, TypeError):
        return [e for e in entries if e != MARKER] or ([MARKER] if marker.exists() else [])
    return [e for e in entries if e != MARKER and e not in listed]


def _nearest_existing(path: Path) -> Path:
    while not path.exists():
        path = path.parent
    return path


def _check_can_write_in(path: Path, where: str) -> None:
    anchor = _nearest_existing(path)
    if not anchor.is_dir():
        raise MrisimInputError(f"{where}: {anchor} is a file, so {path} cannot be made")
    if not os.access(anchor, os.W_OK | os.X_OK):
        raise MrisimInputError(f"{where}: cannot write in {anchor} (permission denied)")


def check_output_dir(out_dir: str | Path, *, where: str = "--out") -> Path:
    """The resolved output folder, if mrisim may write (or replace) it; else one line.

    Parameters
    ----------
    out_dir : str or Path
        The folder asked for.
    where : str
        What named it (``--out``, a file's ``output`` key), for the message.

    Raises
    ------
    MrisimInputError
        The folder is refused (see the module docstring); nothing is touched.
    """
    path = Path(out_dir).expanduser()
    if path.is_symlink():
        raise MrisimInputError(
            f"{where}: {path} is a symbolic link; give a new, empty or earlier mrisim output folder"
        )
    resolved = path.resolve()
    cwd = Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents:
        raise MrisimInputError(
            f"{where}: {path} is the current folder or one above it; give a new or empty folder"
        )
    if resolved.exists():
        if not resolved.is_dir():
            raise MrisimInputError(
                f"{where}: {path} is a file; give a new, empty or earlier mrisim output folder"
            )
        foreign = _foreign_entries(resolved)
        if foreign:
            more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
            raise MrisimInputError(
                f"{where}: {path} holds files mrisim did not write ({foreign[0]}{more}); "
                "give a new, empty or earlier mrisim output folder"
            )
    _check_can_write_in(resolved, where)
    return resolved


def check_writable_file(path: str | Path, *, where: str) -> Path:
    """The resolved path of a file mrisim will write, if its folder is writable; else one line."""
    p = Path(path).expanduser()
    if p.is_symlink() or (p.exists() and not p.is_file()):
        raise MrisimInputError(f"{where}: {p} is not a regular file")
    resolved = p.resolve()
    _check_can_write_in(resolved.parent, where)
    return resolved


@contextlib.contextmanager
def atomic_output_dir(out_dir: str | Path, *, kind: str, where: str = "--out") -> Iterator[Path]:
    """Yield a temporary folder that replaces ``out_dir`` only on success.

    The folder is checked by :func:`check_output_dir` first, made beside
    ``out_dir`` (same file system, so the final rename is atomic) with the
    user's permissions, marked with :data:`MARKER` (``kind`` says what wrote
    it: ``"run"``, ``"study"``) and checked again before it replaces the old
    one. If the body raises, the temporary folder is removed and ``out_dir`` is
    left as it was (absent, or the previous results).
    """
    out = check_output_dir(out_dir, where=where)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    os.chmod(tmp, 0o777 & ~_umask())
    try:
        yield tmp
        marker = {
            "written_by": "mrisim",
            "version": __version__,
            "kind": kind,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "files": _written_files(tmp),
        }
        (tmp / MARKER).write_text(json.dumps(marker, indent=2) + "\n", encoding="utf-8")
        check_output_dir(out_dir, where=where)  # nobody put their files there meanwhile
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = out.parent / f".{out.name}.old-{tmp.name.rsplit('-', 1)[-1]}"
        out.rename(old)
    tmp.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def record_file(path: str | Path) -> None:
    """List a file mrisim wrote in the marker of the mrisim folder it lies in.

    A sweep's table or a seed summary written into a run's folder
    (``results/paper_fig2_slice/seeds.csv``) is then mrisim's there: the next
    run or ``mrisim figures`` may replace the folder instead of refusing it as
    holding a foreign file. A folder without a marker is left as it is (the
    file is the user's to keep).
    """
    p = Path(path).resolve()
    marker = p.parent / MARKER
    try:
        data = json.loads(marker.read_text(encoding="utf-8"))
        files = list(data["files"])
    except (OSError, ValueError, KeyError, TypeError):
        return
    if p.name not in files:
        data["files"] = sorted([*files, p.name])
        tmp = marker.with_name(f"{MARKER}.tmp")
        tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        tmp.replace(marker)


#: The committed results, which only ``mrisim figures`` writes (under its ``--results``).
RESULTS_DIR = Path("results")

#: Where runs go by default: ``mrisim-runs/NAME`` under the current folder (git-ignored in
#: a clone), so that a run never edits the committed :data:`RESULTS_DIR`.
RUNS_DIR = Path("mrisim-runs")


def run_output_dir(name: str, *, results_dir: str | Path = RUNS_DIR) -> Path:
    """The default folder of a run's (or a study's) results: ``results_dir/NAME``.

    ``mrisim run`` without ``--out`` writes under :data:`RUNS_DIR`; ``mrisim
    figures`` passes its ``--results`` (``results/``) for each scenario and study.
    """
    return Path(results_dir) / name


def study_output_dir(name: str, output: str | None, base_dir: Path | None) -> Path:
    """A study file's output folder: its ``output`` relative to the file, else mrisim-runs/NAME."""
    if output is None:
        return run_output_dir(name)
    return (base_dir or Path.cwd()) / output
