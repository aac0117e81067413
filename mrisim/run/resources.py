"""What a run will need (memory, disk) against what the machine has, checked before it starts.

The estimate counts the arrays a run holds at once: every estimator's
k-space and image and the gold standard's, the nominal trajectory, the
reconstructor's plans and density weights, the tracker samples; and the
results file, which holds the same arrays. It errs on the side of more (it
assumes no compression), so that a scenario that cannot fit is refused in one
line instead of failing after minutes, or swapping the machine to a halt.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

__all__ = ["RunSize", "run_size", "available_memory_bytes", "check_resources"]

_COMPLEX = 16  # bytes
_FLOAT = 8
_SAMPLE_OVERHEAD = 400  # bytes of Python objects per tracker sample
_MEMORY_SHARE = 0.8  # of what is available


@dataclass(frozen=True)
class RunSize:
    """Bytes a run needs.

    Attributes
    ----------
    memory : int
        Peak memory of the arrays it holds (bytes).
    output : int
        Size of ``results.h5`` before compression (bytes).
    what : str
        The largest parts, for the message.
    """

    memory: int
    output: int
    what: str


def run_size(
    *, n: int, n_spokes: int, n_readout: int, n_estimators: int, n_samples: int, n_rows: int
) -> RunSize:
    """Estimate a run's memory and output size from its dimensions."""
    kspace = n_spokes * n_readout * _COMPLEX
    image = n * n * _COMPLEX
    per_acquisition = kspace + image + n_spokes * (12 + 3) * _FLOAT
    acquisitions = (n_estimators + 1) * per_acquisition
    trajectory = 4 * n_spokes * n_readout * _FLOAT  # kx, ky and their finufft copies
    plans = 2 * (2 * n) ** 2 * _COMPLEX + n_spokes * n_readout * _FLOAT  # grids and weights
    tracker = n_samples * (n_rows * _FLOAT + _SAMPLE_OVERHEAD)
    memory = acquisitions + trajectory + plans + 2 * tracker
    output = acquisitions + trajectory + n_samples * (n_rows + 2) * _FLOAT
    what = (
        f"{n_estimators + 1} acquisitions of {n_spokes} x {n_readout} samples and {n} x {n} "
        f"images, {n_samples} tracker samples"
    )
    return RunSize(int(memory), int(output), what)


def available_memory_bytes() -> int | None:
    """Memory available to a new process (Linux ``MemAvailable``), or None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:.3g} GiB"


def check_resources(size: RunSize, *, where: str, output_dir: Path | None = None) -> str | None:
    """Why the machine cannot hold the run (one line), or None if it can.

    Parameters
    ----------
    size : RunSize
        The estimate.
    where : str
        What to blame (the scenario file).
    output_dir : Path, optional
        Where ``results.h5`` will go; its file system's free space is checked.
    """
    available = available_memory_bytes()
    if available is not None and size.memory > _MEMORY_SHARE * available:
        return (
            f"{where}: the run would need about {_gib(size.memory)} of memory ({size.what}); "
            f"this machine has {_gib(available)} available; reduce acquisition.n_spokes, "
            "image.n, the number of estimators or the tracker's sample rate"
        )
    if output_dir is not None:
        anchor = Path(output_dir)
        while not anchor.exists() and anchor != anchor.parent:
            anchor = anchor.parent
        free = shutil.disk_usage(anchor).free
        if size.output > free:
            return (
                f"{where}: results.h5 would take up to {_gib(size.output)} ({size.what}); "
                f"{anchor} has {_gib(free)} free"
            )
    return None
