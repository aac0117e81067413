"""The one experiment runner: sweeps and the tracking, robustness and latency studies.

Every experiment is run the same way by :func:`run_experiment`:

1. the timer starts and the file is loaded and validated (:meth:`Experiment.load`);
2. the output folder is placed by the one rule (``--out DIR``, else the
   file's ``output``, else ``mrisim-runs/NAME``; :func:`mrisim.output.study_output_dir`)
   and checked before anything runs;
3. the experiment's jobs go, batch by batch, through the one
   :func:`~mrisim.parallel.parallel_map` (local processes or a
   dask.distributed scheduler); a batch may depend on the results of the one
   before (the latency study tunes, then evaluates);
4. the results become rows (:meth:`Experiment.rows`) and are written: into a
   temporary folder that replaces the output folder atomically, or, for a
   sweep, appended point by point to its resumable table;
5. one line says what was done, in how long, where.

An experiment is a class holding only its own logic: which jobs, which
worker function, which rows, which files (:class:`Experiment`).
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Generator, Hashable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol

from mrisim.output import atomic_output_dir, check_output_dir, output_lock
from mrisim.parallel import parallel_map, worker_count

__all__ = [
    "Batch",
    "FileExperiment",
    "run_file",
    "Experiment",
    "RunContext",
    "Results",
    "output_folder",
    "run_experiment",
]

#: One batch's results, keyed by each job's key.
Results = dict[Hashable, Any]


@dataclass(frozen=True)
class Batch:
    """Jobs that run together through :func:`parallel_map`.

    Attributes
    ----------
    fn : callable
        The module-level worker function (pickled to the workers).
    jobs : sequence of (key, args)
        The jobs, slowest first.
    desc : str
        The progress bar's label.
    on_result : callable, optional
        Called in this process with ``(key, result)`` as each job finishes
        (a sweep appends its rows there).
    """

    fn: Callable[..., Any]
    jobs: Sequence[tuple[Hashable, tuple[Any, ...]]]
    desc: str
    on_result: Callable[[Hashable, Any], None] | None = None


@dataclass
class RunContext:
    """What the runner knows while an experiment runs.

    Attributes
    ----------
    out : Path
        The output folder (resolved).
    where : str
        What named it (``--out`` or the file's ``output``), for messages.
    scheduler : str or None
        The dask.distributed scheduler, None for local processes.
    workers : int or None
        The local worker processes asked for (None: all cores).
    progress : bool
        Whether progress bars and the closing lines are shown.
    t_start : float
        :func:`time.perf_counter` when the run began.
    n_jobs : list of int
        Jobs of each batch run so far.
    """

    out: Path
    where: str
    scheduler: str | None
    workers: int | None
    progress: bool
    t_start: float
    n_jobs: list[int] = field(default_factory=list)

    def wall_s(self) -> float:
        """Seconds since the run began."""
        return time.perf_counter() - self.t_start

    def worker_count(self, n_jobs: int) -> int | None:
        """Local worker processes used for ``n_jobs`` jobs; None on a dask scheduler."""
        return worker_count(self.workers, n_jobs) if self.scheduler is None else None

    def where_run(self, n_jobs: int) -> str:
        """``"N workers"`` or ``"scheduler ADDRESS"``, for the closing line."""
        if self.scheduler is not None:
            return f"scheduler {self.scheduler}"
        return f"{self.worker_count(n_jobs)} workers"


class Experiment(Protocol):
    """One kind of experiment, as :func:`run_experiment` drives it.

    Attributes
    ----------
    kind : str
        What it is in messages and in the output folder's marker (``"study"``).
    atomic : bool
        True: :meth:`write` fills a temporary folder that replaces the output
        folder atomically. False: the experiment writes into the output folder
        itself as results arrive (a sweep's resumable table).
    """

    kind: ClassVar[str]
    atomic: ClassVar[bool]

    @classmethod
    def load(cls, source: str | Path) -> Experiment:
        """Read and validate the file; every setting is checked before anything runs."""

    @property
    def name(self) -> str:
        """The experiment's name (the file's ``name``)."""

    def output(self, out: Path | None) -> tuple[Path, str]:
        """The output folder, ``out`` (``--out DIR``) or the file's, and what names it.

        Most experiments return :func:`output_folder`'s answer.
        """

    def check_output(self, ctx: RunContext) -> None:
        """Refuse an output the experiment may not write (one-line MrisimInputError)."""

    def batches(self, ctx: RunContext) -> Generator[Batch, Results, None]:
        """Yield each batch of jobs; receive its results before yielding the next."""

    def rows(self) -> Sequence[Any]:
        """The experiment's rows, from the results it received."""

    def write(self, folder: Path, rows: Sequence[Any], ctx: RunContext) -> Any:
        """Write the files into ``folder``; return what the run gives back (its summary)."""

    def closing_line(self, rows: Sequence[Any], result: Any, ctx: RunContext) -> str:
        """What was done, after ``[KIND NAME]``: ``"19 settings (..., 2 workers)"``."""


class FileExperiment:
    """What the study kinds share: a spec read from a file, written into one folder.

    The spec has ``name``, ``source`` and ``output_dir()`` (its ``output``
    relative to the file, else ``mrisim-runs/NAME``); the folder is replaced
    atomically. A subclass sets :attr:`kind` and :attr:`loader` and writes the
    rest of :class:`Experiment`: ``batches``, ``rows``, ``write`` and
    ``closing_line``.
    """

    kind: ClassVar[str]
    atomic: ClassVar[bool] = True
    #: The spec's loader (a ``staticmethod``): path -> validated spec.
    loader: ClassVar[Callable[[str | Path], Any]]

    def __init__(self, spec: Any) -> None:
        self.spec = spec

    @classmethod
    def load(cls, source: str | Path) -> Any:
        """The experiment of a file, validated (a one-line error on a bad file)."""
        return cls(cls.loader(source))

    @property
    def name(self) -> str:
        """The file's ``name``."""
        return self.spec.name

    def output(self, out: Path | None) -> tuple[Path, str]:
        """``--out DIR``, else the file's ``output``, else mrisim-runs/NAME."""
        return output_folder(out, self.spec.output_dir(), source=self.spec.source)

    def check_output(self, ctx: RunContext) -> None:
        """Nothing beyond the runner's folder check."""

    @classmethod
    def run(
        cls,
        path: str | Path,
        *,
        out_dir: Path | None = None,
        workers: int | None = None,
        progress: bool = True,
        scheduler: str | None = None,
    ) -> Any:
        """Load a file of this kind and run it; see :func:`run_file`."""
        return run_file(
            cls, path, out_dir=out_dir, workers=workers, progress=progress, scheduler=scheduler
        )


def run_file(
    experiment: type[Experiment],
    path: str | Path,
    *,
    out_dir: Path | None = None,
    workers: int | None = None,
    progress: bool = True,
    scheduler: str | None = None,
) -> Any:
    """Load an experiment file and run it (:func:`run_experiment`).

    Parameters
    ----------
    experiment : type
        The kind (``StudyExperiment``, ...).
    path : str or Path
        The file.
    out_dir : Path, optional
        Output folder; default the file's ``output`` (relative to the file),
        else ``mrisim-runs/NAME``. Replaced atomically: it appears complete or is
        left as it was.
    workers : int, optional
        Local worker processes (default: all cores); 1 runs in this process.
    progress : bool
        Show progress bars and print the closing line.
    scheduler : str, optional
        Address of a running dask.distributed scheduler to run the jobs on
        instead of local processes.

    Returns
    -------
    object
        What the kind's ``write`` returns (its summary).

    Raises
    ------
    MrisimInputError
        A bad file, before anything is run or written.
    """
    t_start = time.perf_counter()
    return run_experiment(
        experiment.load(path),
        out=out_dir,
        scheduler=scheduler,
        workers=workers,
        progress=progress,
        t_start=t_start,
    )


def output_folder(out: Path | None, default: Path, *, source: str | None) -> tuple[Path, str]:
    """The one output rule: ``--out DIR`` if given, else the file's own folder.

    ``default`` is the file's ``output`` relative to the file, else
    ``mrisim-runs/NAME`` (:func:`mrisim.output.study_output_dir`). Returns the
    folder and what names it, for messages.
    """
    if out is not None:
        return out, "--out"
    return default, f"{source}: output"


def run_experiment(
    experiment: Experiment,
    *,
    out: str | Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    t_start: float | None = None,
) -> Any:
    """Run one experiment: place and check its output, run its jobs, write its rows.

    Parameters
    ----------
    experiment : Experiment
        The loaded experiment (``SweepExperiment.load(path)``, ...).
    out : path, optional
        The output folder (``--out DIR``); default the file's ``output``, else
        ``mrisim-runs/NAME``.
    scheduler : str, optional
        Address of a running dask.distributed scheduler; local processes if None.
    workers : int, optional
        Local worker processes (default: all cores); 1 runs in this process.
    progress : bool
        Show progress bars and print the closing line to stderr.
    t_start : float, optional
        When the run began (:func:`time.perf_counter`), if before the file was
        loaded; default now.

    Returns
    -------
    object
        What the experiment's :meth:`~Experiment.write` returns.

    Raises
    ------
    MrisimInputError
        A bad file or an output that may not be written, before anything runs.
    """
    t_start = time.perf_counter() if t_start is None else t_start
    folder, where = experiment.output(None if out is None else Path(out))
    if experiment.atomic:
        folder = check_output_dir(folder, where=where)  # before anything is run
    ctx = RunContext(folder, where, scheduler, workers, progress, t_start)
    experiment.check_output(ctx)
    with (
        output_lock(folder, where=where) if experiment.atomic else contextlib.nullcontext()
    ):  # one process at a time (a sweep locks its table itself)
        return _run_checked(experiment, ctx)


def _run_checked(experiment: Experiment, ctx: RunContext) -> Any:
    """Steps 3 to 5 of :func:`run_experiment`, the output checked (and locked)."""
    folder, where = ctx.out, ctx.where
    scheduler, workers, progress = ctx.scheduler, ctx.workers, ctx.progress
    stages = experiment.batches(ctx)
    with contextlib.closing(stages):  # an exception ends the stages (a sweep's lock) at once
        results: Results | None = None
        while True:
            try:
                batch = stages.send(results) if results is not None else next(stages)
            except StopIteration:
                break
            results = {}
            ctx.n_jobs.append(len(batch.jobs))
            for key, value in parallel_map(
                batch.fn,
                batch.jobs,
                scheduler=scheduler,
                workers=workers,
                progress=progress,
                desc=batch.desc,
            ):
                if batch.on_result is not None:
                    batch.on_result(key, value)
                results[key] = value
    rows = experiment.rows()
    if experiment.atomic:
        with atomic_output_dir(folder, kind=experiment.kind, where=where) as tmp:
            result = experiment.write(tmp, rows, ctx)
    else:
        result = experiment.write(folder, rows, ctx)
    if progress:
        print(
            f"[{experiment.kind} {experiment.name}] {experiment.closing_line(rows, result, ctx)} "
            f"in {ctx.wall_s():.1f} s wall -> {folder}",
            file=sys.stderr,
        )
    return result
