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

Files mrisim writes one by one (``mrisim trace --to-csv/--plot``, a sweep's
table) follow the same rule (:func:`check_output_file`): the path may be new
or a file mrisim wrote, recorded in its folder's marker or, in a folder mrisim
does not own, in that folder's :data:`FILES_RECORD`; anything else is refused
before any work, and so are the input file itself, a missing folder and an
extension the format does not match. Such a file is written to a temporary
file beside it and renamed into place (:func:`atomic_output_file`).

One process at a time writes an output: :func:`output_lock` takes a lock file
beside it (``.NAME.mrisim-lock``, released when the process ends, however it
ends) and refuses a second process in one line.

Interrupts leave nothing behind: SIGINT and SIGTERM are both raised as
:class:`Interrupted` where :func:`interrupts_raised` is in force (the command
line), a temporary ``.NAME.partial-PID-XXXX`` is removed as the exception
passes, and one whose process is gone (SIGKILL) is removed by the next write
into the same output. :func:`deferred_interrupts` holds a signal back while
h5py writes (h5py swallows an exception raised inside its callbacks).

Folders and files get the user's normal permissions (the umask), not the
private mode of a temporary folder.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from mrisim import __version__
from mrisim.errors import MrisimInputError

__all__ = [
    "FILES_RECORD",
    "Interrupted",
    "LOCK_SUFFIX",
    "MARKER",
    "atomic_output_file",
    "check_output_file",
    "deferred_interrupts",
    "interrupts_raised",
    "is_mrisim_file",
    "output_lock",
    "remove_stale_partials",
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

#: The file that lists what mrisim wrote in a folder it does not own (a user's folder):
#: those files are mrisim's to replace, the folder stays the user's.
FILES_RECORD = ".mrisim-files.json"

#: The ending of a lock file: ``.NAME.mrisim-lock`` beside the output NAME it guards.
LOCK_SUFFIX = ".mrisim-lock"


def _bookkeeping(name: str) -> bool:
    """Whether a file name is mrisim's own record (a marker, a files record, a lock)."""
    return name in (MARKER, FILES_RECORD) or name.endswith(LOCK_SUFFIX)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _written_files(folder: Path) -> list[str]:
    """Every file below ``folder``, relative, sorted (the marker's list)."""
    return sorted(
        str(p.relative_to(folder))
        for p in folder.rglob("*")
        if p.is_file() and not _bookkeeping(p.name)
    )


def _foreign_entries(folder: Path) -> list[str]:
    """What ``folder`` holds that the marker does not list (everything, without a marker)."""
    entries = sorted(
        str(p.relative_to(folder))
        for p in folder.rglob("*")
        if (not p.is_dir() or p.is_symlink())
        and not (p.parent == folder and p.name != MARKER and _bookkeeping(p.name))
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


def _partial_prefix(out: Path, what: str) -> str:
    """``.NAME.partial-PID-`` (or ``.old-``): the pid says whether its writer still lives."""
    return f".{out.name}.{what}-{os.getpid()}-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_partials(out: str | Path) -> list[Path]:
    """Remove what an ended process left beside ``out``; return what was removed.

    A temporary ``.NAME.partial-PID-XXXX`` (folder or file) whose process
    ``PID`` is gone (killed with SIGKILL, or the machine stopped) is removed.
    A ``.NAME.old-PID-XXXX`` folder is the previous output, set aside just
    before the new one took its place: it is put back if ``NAME`` is missing
    (the process died between the two renames), else removed.
    """
    out = Path(out)
    if not out.parent.is_dir():
        return []
    pattern = re.compile(rf"^\.{re.escape(out.name)}\.(partial|old)-(\d+)-[^/]*$")
    removed = []
    for entry in sorted(out.parent.iterdir()):
        match = pattern.match(entry.name)
        if match is None or _alive(int(match.group(2))):
            continue
        if match.group(1) == "old" and not out.exists() and entry.is_dir():
            entry.rename(out)
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        removed.append(entry)
    return removed


@contextlib.contextmanager
def atomic_output_dir(out_dir: str | Path, *, kind: str, where: str = "--out") -> Iterator[Path]:
    """Yield a temporary folder that replaces ``out_dir`` only on success.

    The folder is checked by :func:`check_output_dir` first and locked
    (:func:`output_lock`); what an ended process left beside it is removed
    (:func:`remove_stale_partials`). The temporary folder
    ``.NAME.partial-PID-XXXX`` is made beside ``out_dir`` (same file system,
    so the final rename is atomic) with the user's permissions, marked with
    :data:`MARKER` (``kind`` says what wrote it: ``"run"``, ``"study"``) and
    checked again before it replaces the old one. If the body raises (an
    interrupt included), the temporary folder is removed and ``out_dir`` is
    left as it was (absent, or the previous results).
    """
    out = check_output_dir(out_dir, where=where)
    out.parent.mkdir(parents=True, exist_ok=True)
    with output_lock(out, where=where):
        remove_stale_partials(out)
        tmp = Path(tempfile.mkdtemp(prefix=_partial_prefix(out, "partial"), dir=out.parent))
        try:
            os.chmod(tmp, 0o777 & ~_umask())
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
            with deferred_interrupts():  # the two renames happen together or not at all
                old = None
                if out.exists():
                    old = out.parent / (_partial_prefix(out, "old") + tmp.name.rsplit("-", 1)[-1])
                    out.rename(old)
                tmp.rename(out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def _record_path(folder: Path) -> Path:
    """The folder's marker if mrisim owns it, else its :data:`FILES_RECORD`."""
    marker = folder / MARKER
    return marker if marker.exists() else folder / FILES_RECORD


def _listed(record: Path) -> list[str] | None:
    try:
        return list(json.loads(record.read_text(encoding="utf-8"))["files"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def is_mrisim_file(path: str | Path) -> bool:
    """Whether mrisim wrote ``path``: listed in its folder's marker or :data:`FILES_RECORD`."""
    p = Path(path).resolve()
    return any(p.name in (_listed(p.parent / name) or []) for name in (MARKER, FILES_RECORD))


def record_file(path: str | Path) -> None:
    """List a file mrisim writes in the record of the folder it lies in.

    In an mrisim folder the file joins the folder's marker: a sweep's table or
    a seed summary written into a run's folder
    (``results/paper_fig2_slice/seeds.csv``) is then mrisim's there, and the
    next run or ``mrisim figures`` may replace the folder instead of refusing
    it as holding a foreign file. In any other folder the file is listed in
    the folder's :data:`FILES_RECORD`: mrisim may replace that file later
    (:func:`check_output_file`), but the folder stays the user's
    (:func:`check_output_dir` still refuses it). Call it before the file is
    first written, so that an interrupted write is still recognised.
    """
    p = Path(path).resolve()
    record = _record_path(p.parent)
    files = _listed(record)
    if files is None:
        if record.exists():
            return  # a damaged marker: leave it (the folder is then refused)
        files = []
    if p.name in files:
        return
    data = (
        json.loads(record.read_text(encoding="utf-8"))
        if record.exists()
        else {"written_by": "mrisim", "version": __version__, "kind": "files"}
    )
    data["files"] = sorted([*files, p.name])
    fd, tmp = tempfile.mkstemp(prefix=f"{record.name}.", suffix=LOCK_SUFFIX, dir=p.parent)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(json.dumps(data, indent=2) + "\n")
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, record)


def check_output_file(
    path: str | Path,
    *,
    where: str,
    suffixes: Sequence[str],
    inputs: Sequence[str | Path] = (),
    make_folder: bool = False,
) -> Path:
    """The resolved path of a single file mrisim is to write, if the rule allows; else one line.

    Parameters
    ----------
    path : str or Path
        The file asked for (``--to-csv``, ``--plot``, a sweep's table).
    where : str
        What named it, for the message.
    suffixes : sequence of str
        The endings the format allows (``(".csv",)``), compared case-blind.
    inputs : sequence of path
        Files the command reads; writing over one is refused.
    make_folder : bool
        Whether a missing folder is made (a sweep's ``results/NAME/``); by
        default a missing folder is refused (a mistyped path).

    Raises
    ------
    MrisimInputError
        The path is not a regular file or a new name, has another ending, is
        an input, lies in a folder that does not exist or cannot be written,
        or is an existing file mrisim did not write (:func:`is_mrisim_file`).
    """
    p = Path(path).expanduser()
    if p.suffix.lower() not in {s.lower() for s in suffixes}:
        raise MrisimInputError(
            f"{where}: {p} does not end in {' or '.join(suffixes)}, the format it is written in"
        )
    if p.is_symlink() or (p.exists() and not p.is_file()):
        raise MrisimInputError(f"{where}: {p} is not a regular file")
    resolved = p.resolve()
    for source in inputs:
        if Path(source).expanduser().resolve() == resolved:
            raise MrisimInputError(f"{where}: {p} is the input file; give another name")
    if not make_folder and not resolved.parent.is_dir():
        raise MrisimInputError(f"{where}: the folder {p.parent} does not exist")
    if resolved.exists() and not is_mrisim_file(resolved):
        raise MrisimInputError(
            f"{where}: {p} exists and mrisim did not write it; move it away or give another name"
        )
    _check_can_write_in(resolved.parent, where)
    return resolved


@contextlib.contextmanager
def atomic_output_file(path: str | Path, *, where: str) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` that replaces it only on success.

    ``path`` should have passed :func:`check_output_file`. The file is locked
    (:func:`output_lock`) and recorded (:func:`record_file`); the temporary
    ``.NAME.partial-PID-XXXX.SUFFIX`` keeps the ending (a plotting library
    picks the format from it) and is removed if the body raises.
    """
    out = Path(path)
    with output_lock(out, where=where):
        remove_stale_partials(out)
        fd, name = tempfile.mkstemp(
            prefix=_partial_prefix(out, "partial"), suffix=out.suffix, dir=out.parent
        )
        os.close(fd)
        tmp = Path(name)
        try:
            yield tmp
            os.chmod(tmp, 0o666 & ~_umask())
            record_file(out)
            os.replace(tmp, out)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise


# --------------------------------------------------------------------------- one writer


_held_locks: dict[Path, tuple[int, int]] = {}  # lock file -> (fd, depth) in this process
_locks_guard = threading.Lock()


def _lock_path(out: Path) -> Path:
    return out.parent / f".{out.name}{LOCK_SUFFIX}"


@contextlib.contextmanager
def output_lock(out: str | Path, *, where: str) -> Iterator[None]:
    """Hold the one-writer lock of an output (a folder or a file) while the body runs.

    The lock is ``.NAME.mrisim-lock`` beside ``out``, an ``flock`` the system
    releases when the process ends, however it ends: a lock file left by a
    killed process does not block the next run. The lock is re-entrant within
    a process.

    Raises
    ------
    MrisimInputError
        Another process holds the lock (its pid is named); nothing is touched.
    """
    lock = _lock_path(Path(out).resolve())
    with _locks_guard:
        held = _held_locks.get(lock)
        if held is not None:
            _held_locks[lock] = (held[0], held[1] + 1)
    if held is not None:
        try:
            yield
        finally:
            with _locks_guard:
                fd, depth = _held_locks[lock]
                _held_locks[lock] = (fd, depth - 1)
        return
    lock.parent.mkdir(parents=True, exist_ok=True)
    fd = _acquire(lock, where=where, out=Path(out))
    with _locks_guard:
        _held_locks[lock] = (fd, 1)
    try:
        yield
    finally:
        with _locks_guard:
            del _held_locks[lock]
        with contextlib.suppress(OSError):
            lock.unlink()
        os.close(fd)


def _acquire(lock: Path, *, where: str, out: Path) -> int:
    """Open and ``flock`` the lock file (the same file that is on disk afterwards)."""
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            try:
                holder = lock.read_text(encoding="utf-8").strip() or "?"
            except OSError:
                holder = "?"
            raise MrisimInputError(
                f"{where}: another mrisim process (pid {holder}) is writing {out}; "
                "wait for it to end or choose another output"
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:  # not a file its last holder removed while we opened it
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            return fd
        os.close(fd)


# --------------------------------------------------------------------------- interrupts


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM, raised in the main thread as Ctrl-C is.

    Attributes
    ----------
    signum : int
        The signal; a command's exit status is ``128 + signum`` (130, 143).
    """

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


INTERRUPT_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _raise_interrupted(signum: int, frame: object) -> None:
    for s in INTERRUPT_SIGNALS:  # a second signal must not cut the clean-up of the first
        signal.signal(s, signal.SIG_IGN)
    raise Interrupted(signum)


@contextlib.contextmanager
def interrupts_raised() -> Iterator[None]:
    """While the body runs, SIGINT and SIGTERM both raise :class:`Interrupted`.

    So every stage unwinds the same way on either signal: temporary folders
    are removed, the earlier output is left as it was. Outside the main
    thread this does nothing (only the main thread may set handlers).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise_interrupted) for s in INTERRUPT_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back until the body is done, then deliver the first.

    h5py calls Python from inside HDF5, where an exception raised by a signal
    handler is printed and ignored ("Exception ignored in ..."): the interrupt
    would be lost and the run would finish. Inside this block a signal is only
    remembered; when the block ends the previous handlers are back and the
    signal is raised again, so it interrupts at a point where it can unwind.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous = {
        s: signal.signal(s, lambda signum, frame: pending.append(signum)) for s in INTERRUPT_SIGNALS
    }
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if pending:
            signal.raise_signal(pending[0])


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
