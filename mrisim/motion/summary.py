"""``mrisim trace FILE``: what a motion recording holds, at a glance.

:func:`summarize` reads a file in any replay format
(:mod:`mrisim.motion.formats`), takes its poses relative to the first sample
(``R_rel = R(t) R(t0)^T``, ``d_rel = d(t) - R_rel d(t0)``, on mrisim's axes)
and reports its duration, sample rate, gaps, the largest rotation and
translation from the first pose, the peak speeds and the motion-free
fraction. The motion-free time uses the robust rule of
:mod:`mrisim.motion.stillness` (poses smoothed over :data:`SMOOTH_S`, thresholds at
:data:`NOISE_FACTOR` times the median speed, still runs of at least
:data:`MIN_STILL_S`), since a recording carries its own noise.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mrisim.motion.formats import Recording, load_recording, relative_to
from mrisim.motion.formats.quaternions import as_rotvec
from mrisim.motion.formats.recording import as_rotations, rotation_angles_deg
from mrisim.motion.stillness import smoothed_poses, speeds, still_from_speeds
from mrisim.motion.trace_files import write_trace_csv

__all__ = ["TraceSummary", "summarize", "format_summary", "trace_figure", "write_mrisim_csv"]

#: Robust still detection of the summary (see mrisim.motion.stillness).
SMOOTH_S = 0.2
NOISE_FACTOR = 3.0
STILL_DEG_PER_S = 0.05
STILL_MM_PER_S = 0.05
MIN_STILL_S = 1.0
#: An interval longer than this times the median one is a gap.
GAP_FACTOR = 1.5
#: At most about this many samples are drawn by ``--plot`` (every k-th one).
PLOT_POINTS = 20_000


@dataclass(frozen=True)
class TraceSummary:
    """The numbers ``mrisim trace`` prints (and writes with ``--json``)."""

    file: str
    format: str
    n_samples: int
    duration_s: float
    sample_rate_hz: float
    timed: bool
    n_gaps: int
    longest_gap_s: float
    max_rotation_deg: float
    max_translation_mm: float
    peak_angular_speed_deg_per_s: float
    peak_speed_mm_per_s: float
    motion_free_fraction: float

    def to_json(self) -> dict:
        """A JSON-ready dict (keys as the attributes)."""
        return asdict(self)


def relative_poses(rec: Recording) -> tuple[NDArray, NDArray]:
    """The recording's poses relative to its first sample."""
    return relative_to(rec.rotations, rec.translations_mm, rec.rotations[0], rec.translations_mm[0])


def smoothed_speeds(t_s: NDArray, rot: NDArray, d: NDArray) -> tuple[NDArray, NDArray]:
    """Angular (deg/s) and translational (mm/s) speeds of the poses smoothed over SMOOTH_S."""
    smooth_rot, smooth_d = smoothed_poses(t_s, rot, d, SMOOTH_S)
    return speeds(t_s, smooth_rot, smooth_d)


def motion_free(
    t_s: NDArray, rot: NDArray, d: NDArray, *, speeds_of: tuple[NDArray, NDArray] | None = None
) -> NDArray[np.bool_]:
    """The robust motion-free mask of the summary (``speeds_of``: :func:`smoothed_speeds`)."""
    still = np.ones(t_s.size, dtype=bool)
    if t_s.size >= 2:
        ang, lin = smoothed_speeds(t_s, rot, d) if speeds_of is None else speeds_of
        still = still_from_speeds(
            ang,
            lin,
            still_deg_per_s=STILL_DEG_PER_S,
            still_mm_per_s=STILL_MM_PER_S,
            noise_factor=NOISE_FACTOR,
        )
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if t_s[b - 1] - t_s[a] < MIN_STILL_S - 1e-9:
            still[a:b] = False
    return still


def summarize(rec: Recording) -> TraceSummary:
    """The summary of a recording (on mrisim's axes)."""
    t = rec.t_s
    rot, d = relative_poses(rec)
    dt = np.diff(t)
    period = float(np.median(dt))
    gaps = dt[dt > GAP_FACTOR * period]
    ang, lin = smoothed_speeds(t, rot, d)
    mf = motion_free(t, rot, d, speeds_of=(ang, lin))
    return TraceSummary(
        file=str(rec.path),
        format=rec.format,
        n_samples=rec.n_samples,
        duration_s=float(t[-1] - t[0]),
        sample_rate_hz=1.0 / period,
        timed=rec.timed,
        n_gaps=int(gaps.size),
        longest_gap_s=float(gaps.max()) if gaps.size else 0.0,
        max_rotation_deg=float(rotation_angles_deg(rot).max()),
        max_translation_mm=float(np.linalg.norm(d, axis=1).max()),
        peak_angular_speed_deg_per_s=float(ang.max()),
        peak_speed_mm_per_s=float(lin.max()),
        motion_free_fraction=float(mf.mean()),
    )


def format_summary(s: TraceSummary) -> str:
    """The summary as a few lines of text."""
    clock = "time stamps" if s.timed else "sample_period_s"
    gaps = "none" if not s.n_gaps else f"{s.n_gaps} (longest {s.longest_gap_s:.3g} s)"
    return "\n".join(
        [
            f"{s.file}: {s.format}, {s.n_samples} samples",
            f"  duration        {s.duration_s:.3f} s at {s.sample_rate_hz:.4g} Hz ({clock})",
            f"  gaps            {gaps}",
            f"  max rotation    {s.max_rotation_deg:.3f} deg from the first pose",
            f"  max translation {s.max_translation_mm:.3f} mm from the first pose",
            f"  peak speeds     {s.peak_angular_speed_deg_per_s:.3g} deg/s, "
            f"{s.peak_speed_mm_per_s:.3g} mm/s (poses smoothed over {SMOOTH_S} s)",
            f"  motion-free     {100 * s.motion_free_fraction:.1f} % of the samples",
        ]
    )


def mrisim_parameters(rec: Recording) -> tuple[NDArray, NDArray]:
    """Times from 0 and mrisim's six parameters of the poses relative to the first sample."""
    rot, d = relative_poses(rec)
    euler = as_rotations(rot).as_euler("xyz", degrees=True)
    return rec.t_s - rec.t_s[0], np.column_stack([d, euler])


def write_mrisim_csv(rec: Recording, path: Path) -> None:
    """Write the recording as mrisim's trace CSV (relative to its first sample, t from 0)."""
    t, params = mrisim_parameters(rec)
    write_trace_csv(path, t, params, decimals=6)


def trace_figure(rec: Recording, path: Path) -> None:
    """Translations and rotation-vector components against time, motion-free time shaded."""
    from matplotlib.figure import Figure

    rot, d = relative_poses(rec)
    mf = motion_free(rec.t_s, rot, d)
    step = max(1, rec.n_samples // PLOT_POINTS)  # decimated for drawing only
    t, rot, d, mf = rec.t_s[::step] - rec.t_s[0], rot[::step], d[::step], mf[::step]
    rv = np.degrees(as_rotvec(as_rotations(rot)))
    fig = Figure(figsize=(8, 5), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    for ax, values, unit in ((axes[0], d, "mm"), (axes[1], rv, "deg")):
        for j, name in enumerate("xyz"):
            ax.plot(t, values[:, j], lw=1, label=name)
        lo, hi = ax.get_ylim()
        ax.fill_between(t, lo, hi, where=mf, color="0.9", step="mid", label="motion-free")
        ax.set_ylim(lo, hi)
        ax.set_ylabel(("translation" if unit == "mm" else "rotation vector") + f" ({unit})")
        ax.legend(loc="upper right", fontsize=8, ncols=4)
    axes[1].set_xlabel("time from the first sample (s)")
    fig.suptitle(f"{Path(rec.path).name} ({rec.format}), relative to the first sample")
    fig.savefig(path, dpi=100)


def load_for_trace(path: Path, *, format: str | None, sample_period_s: float | None) -> Recording:
    """The recording for ``mrisim trace`` (one-line error naming the file)."""
    if sample_period_s is not None and not (math.isfinite(sample_period_s) and sample_period_s > 0):
        from mrisim.errors import MrisimInputError

        raise MrisimInputError(f"--sample-period-s: must be > 0, got {sample_period_s}")
    return load_recording(path, format=format, sample_period_s=sample_period_s, where=str(path))
