"""The one parallel map of mrisim: a run's estimators, sweeps and studies run their jobs through it.

Jobs run in this process (one worker), in local worker processes, or on a
running dask.distributed cluster (``scheduler=ADDRESS``), with no other
change. Results come back as they finish, each with its job's key, so that a
caller keys its results by what a job is, not by where it stood in a list.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Hashable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, TypeVar

from tqdm import tqdm

__all__ = ["parallel_map", "worker_count", "longest_first"]

K = TypeVar("K", bound=Hashable)
R = TypeVar("R")


def worker_count(workers: int | None, n_jobs: int) -> int:
    """Worker processes to use: ``workers`` (default all cores), at most one per job."""
    return max(1, min(workers or os.cpu_count() or 1, n_jobs))


def longest_first(
    jobs: Sequence[tuple[K, tuple[Any, ...]]], cost: Callable[[K], float]
) -> list[tuple[K, tuple[Any, ...]]]:
    """The jobs ordered by ``cost(key)``, the largest first (ties keep their order).

    The longest-processing-time-first order: started in this order on ``W``
    workers, the last job to finish ends at most ``4/3 - 1/(3W)`` times the
    best possible finishing time (Graham 1969), where an unlucky order can
    leave one worker running the longest job alone at the end.
    """
    return sorted(jobs, key=lambda job: -cost(job[0]))


def parallel_map(
    fn: Callable[..., R],
    jobs: Sequence[tuple[K, tuple[Any, ...]]],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
    desc: str = "jobs",
) -> Iterator[tuple[K, R]]:
    """Run ``fn(*args)`` for every ``(key, args)`` job; yield ``(key, result)`` as each finishes.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled to the workers).
    jobs : sequence of (key, args)
        What to run; started in the order given (put the slowest first).
    scheduler : str, optional
        Address of a running dask.distributed scheduler; local processes if None.
    workers : int, optional
        Local worker processes (default all cores); 1 runs in this process.
    progress : bool
        Show a progress bar.
    desc : str
        Label of the progress bar.

    Notes
    -----
    Local workers are started with "spawn", not fork: a forked child can
    inherit finufft's FFTW/OpenMP locks held by another thread of the parent
    and deadlock in its first plan. An exception in a job propagates (the
    remaining jobs are cancelled); a caller that wants one job's failure to
    cost only that job catches it inside ``fn``.

    Local workers end with this process: when it raises (an interrupt
    included) they are terminated before the exception goes on, and each
    worker watches its parent and exits as soon as the parent is gone
    (:func:`_watch_parent`), so a SIGKILL of the parent leaves none behind.
    Workers ignore SIGINT: Ctrl-C reaches the whole process group, and the
    parent alone answers it (one line, not a traceback per worker).
    """
    bar = tqdm(total=len(jobs), desc=desc, unit="job", disable=not progress)
    try:
        for key, result in _dispatch(fn, jobs, scheduler, workers):
            bar.update()
            yield key, result
    finally:
        bar.close()


def _dispatch(
    fn: Callable[..., R],
    jobs: Sequence[tuple[K, tuple[Any, ...]]],
    scheduler: str | None,
    workers: int | None,
) -> Iterator[tuple[K, R]]:
    if not jobs:
        return
    if scheduler is not None:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed

        with Client(scheduler) as client:
            futures = {client.submit(fn, *args, pure=False): key for key, args in jobs}
            for fut in dask_completed(list(futures)):
                yield futures[fut], fut.result()
        return
    n_workers = worker_count(workers, len(jobs))
    if n_workers == 1:
        for key, args in jobs:
            yield key, fn(*args)
        return
    context = multiprocessing.get_context("spawn")
    before = set(multiprocessing.active_children())
    pool = ProcessPoolExecutor(
        max_workers=n_workers,
        mp_context=context,
        initializer=_watch_parent,
        initargs=(os.getpid(),),
    )
    try:
        futures = {pool.submit(fn, *args): key for key, args in jobs}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    except BaseException:
        for worker in set(multiprocessing.active_children()) - before:
            worker.terminate()  # a running job is not waited for
        # quick now that no worker runs: the pool's thread ends and its semaphores are freed
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


#: Seconds between a worker's looks at its parent.
PARENT_POLL_S = 0.25


def _watch_parent(parent_pid: int) -> None:
    """A worker's initializer: ignore SIGINT, and exit as soon as the parent is gone.

    (And give tqdm a thread lock: a terminated worker leaves no semaphore behind.)

    A daemon thread compares :func:`os.getppid` with the parent's pid (an
    orphan is handed to another process); the parent's death by any signal,
    SIGKILL included, ends the worker within :data:`PARENT_POLL_S`.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # tqdm would make a multiprocessing lock (a named semaphore) in each worker, which a
    # terminated worker cannot free: the resource tracker would warn of it. Workers show
    # no bars, so a thread lock does.
    tqdm.set_lock(threading.RLock())

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="mrisim-watch-parent", daemon=True).start()
