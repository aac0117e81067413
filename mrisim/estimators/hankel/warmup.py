"""Compiling the Hankel solvers' numba kernels once, outside any timed step.

The kernels are compiled by numba on their first call and cached on disk
(``cache=True``: numba's cache directory, by default ``__pycache__`` beside the
modules, or ``NUMBA_CACHE_DIR``). A fresh installation therefore pays the
compilation once, and every later process only loads the cache.
:func:`compile_kernels` makes that first call on a small generated window,
for every kernel the solvers use, with the argument types they always use
(:mod:`~mrisim.estimators.hankel.kernel_args`); :func:`ensure_compiled` does
it once per process. :class:`~mrisim.estimators.hankel.HankelEstimator` calls
:func:`ensure_compiled` in ``reset``, before the first sample, so that neither
the compilation nor the loading of the cache falls in a timed step; the
``mrisim warmup`` command calls :func:`compile_kernels` after an installation,
so that the first run does not compile either. ``docs/hankel.md`` records
what it costs.

Progress: :func:`warm_up` shows a bar over the solvers' kernels
(:func:`kernels`; counted as ready once compiled or loaded), with the kernel
numba is compiling as its postfix; it listens to numba's ``numba:compile``
events, which a load from the cache does not send. :func:`ensure_compiled`
says in one line (:data:`COMPILING_NOTE`, on stderr) when it has to compile,
not when it only loads the cache.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from types import ModuleType

import numpy as np
from numba.core import event
from numba.core.dispatcher import Dispatcher
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from mrisim.estimators.hankel import active_kernels, admm_kernels, window
from mrisim.estimators.hankel.window import solve_window
from mrisim.tracker.samples import default_points_mm, default_vectors, observation_matrix

__all__ = [
    "COMPILING_NOTE",
    "WarmupReport",
    "compile_kernels",
    "ensure_compiled",
    "kernels",
    "warm_up",
]

_COMPILED = False

#: The modules that hold the solvers' numba kernels.
KERNEL_MODULES: tuple[ModuleType, ...] = (active_kernels, admm_kernels, window)

#: The one line a first use prints when it has to compile (no ``mrisim warmup`` before).
COMPILING_NOTE = (
    "mrisim: compiling the Hankel solvers' numba kernels into numba's cache "
    "(once per installation, about a minute; `mrisim warmup` does it ahead)"
)


def kernels() -> dict[str, Dispatcher]:
    """Every numba kernel of the solvers, by ``module.name`` (``active_kernels._pcg``)."""
    found = {}
    for module in KERNEL_MODULES:
        short = module.__name__.rsplit(".", 1)[-1]
        for name, obj in vars(module).items():
            if isinstance(obj, Dispatcher) and obj.py_func.__module__ == module.__name__:
                found[f"{short}.{name}"] = obj
    return found


@dataclass(frozen=True)
class WarmupReport:
    """What a warm-up did.

    Attributes
    ----------
    seconds : float
        Wall time (s).
    compiled : list of str
        The kernels numba compiled (and wrote to its cache), in order.
    loaded : list of str
        The others: loaded from the cache (a kernel called only from other
        kernels comes with its caller's cached code) or loaded before.
    n_kernels : int
        The solvers' kernels (:func:`kernels`).
    """

    seconds: float
    compiled: list[str]
    loaded: list[str]
    n_kernels: int


class _CompileWatch(event.Listener):
    """Hears numba compile one of the solvers' kernels: keeps the names, moves the bar."""

    def __init__(
        self,
        found: dict[str, Dispatcher],
        *,
        bar: tqdm | None,
        on_first_compile: Callable[[], None] | None,
    ) -> None:
        self._names = {id(d): name for name, d in found.items()}
        self._found = found
        self._bar = bar
        self._on_first_compile = on_first_compile
        self.compiled: list[str] = []

    def ready(self) -> int:
        """Kernels compiled or loaded so far: those with a specialisation of their own (a
        kernel only called from a cached one is loaded with it, and counts at the end)."""
        return sum(1 for d in self._found.values() if d.overloads)

    def show(self, doing: str = "", *, done: bool = False) -> None:
        if self._bar is not None:
            self._bar.n = len(self._found) if done else self.ready()
            self._bar.set_postfix_str(doing, refresh=False)
            self._bar.refresh()

    def on_start(self, ev: event.Event) -> None:
        name = self._names.get(id(ev.data["dispatcher"]))
        if name is None:
            return
        if self._on_first_compile is not None and not self.compiled:
            self._on_first_compile()
        self.compiled.append(name)
        self.show(f"compiling {name}")

    def on_end(self, ev: event.Event) -> None:
        if id(ev.data["dispatcher"]) in self._names:
            self.show()


@contextmanager
def _watching(watch: _CompileWatch) -> Iterator[None]:
    event.register("numba:compile", watch)
    try:
        yield
    finally:
        event.unregister("numba:compile", watch)


def _window(n_samples: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A small nod seen by the default tracker: samples (n, 18) and B (18, 12)."""
    b = observation_matrix(default_points_mm(), default_vectors())
    angles = np.deg2rad(2.0) * np.sin(np.linspace(0.0, 2.0, n_samples))
    rot = Rotation.from_rotvec(np.outer(angles, [1.0, 0.0, 0.0])).as_matrix()
    x = np.concatenate(
        [rot.transpose(0, 2, 1).reshape(n_samples, 9), np.outer(angles, [0.0, 20.0, 10.0])],
        axis=1,
    )
    return x @ b.T + 0.1 * rng.standard_normal((n_samples, b.shape[0])), b


def _calls() -> list[tuple[str, Callable[[], object]]]:
    """The calls that reach every kernel: each solver path once, on a small window."""
    rng = np.random.default_rng(0)
    y, b = _window(12, rng)
    eps = np.full(b.shape[0], 0.1)
    state: dict[str, object] = {}

    def cold() -> None:
        state["cold"] = solve_window(y[:-1], b, eps, 1)

    def warm() -> None:
        start = state["cold"].warm.shifted(1)  # type: ignore[attr-defined]
        _ = solve_window(y[1:], b, eps, 1, warm=start).objective

    def admm() -> None:
        start = state["cold"].warm.shifted(1)  # type: ignore[attr-defined]
        solve_window(y[1:], b, eps, 1, solver="admm", warm=start)

    return [("active set, cold", cold), ("active set, warm", warm), ("ADMM", admm)]


def warm_up(
    *, progress: bool = False, on_first_compile: Callable[[], None] | None = None
) -> WarmupReport:
    """Call every kernel once: compiles it, or loads it from numba's cache.

    Runs a cold and a warm window of the active-set solver (the ADMM's cold
    start, the feasible start, the active-set kernel, the bound rule), the
    objective and an ADMM window.

    Parameters
    ----------
    progress : bool
        Show a bar over the kernels, naming the one being compiled (stderr).
    on_first_compile : callable, optional
        Called once, before the first kernel numba has to compile (not for
        loads from the cache).
    """
    global _COMPILED
    start = time.perf_counter()
    found = kernels()
    bar = tqdm(
        total=len(found), desc="numba kernels", unit="kernel", disable=not progress, leave=True
    )
    watch = _CompileWatch(
        found, bar=None if bar.disable else bar, on_first_compile=on_first_compile
    )
    try:
        with _watching(watch):
            for stage, call in _calls():
                watch.show(stage)
                call()
        watch.show(done=True)
    finally:
        bar.close()
    _COMPILED = True
    compiled = list(dict.fromkeys(watch.compiled))
    loaded = [n for n in found if n not in compiled]
    return WarmupReport(time.perf_counter() - start, compiled, loaded, len(found))


def compile_kernels() -> float:
    """:func:`warm_up` without progress; its wall time (s)."""
    return warm_up().seconds


def _say_compiling() -> None:
    tqdm.write(COMPILING_NOTE, file=sys.stderr)


def ensure_compiled() -> None:
    """:func:`warm_up`, once per process; one line on stderr if it has to compile."""
    if not _COMPILED:
        warm_up(on_first_compile=_say_compiling)
