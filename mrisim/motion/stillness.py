"""Which samples of a rigid trajectory are still: speed thresholds that cope with noise.

A sample is still when the angular and translational speeds of both
intervals next to it are below their thresholds. For a noise-free truth the
thresholds are small fixed speeds. A real recording carries its own noise and
jitter: differentiating it sample by sample gives a speed floor far above
any fixed threshold, and the head counts as moving almost everywhere. Two
options make the rule robust (both off by default, which is the noise-free
rule):

- ``smooth_s``: the poses are first smoothed by a centred moving average of
  that length (rotation vectors relative to the first sample, and
  translations), which lowers the noise in the speed by about the square
  root of the window's sample count squared (a difference of two means);
- ``noise_factor``: each threshold is raised to ``noise_factor`` times the
  median of its speed over the recording. A recording that is still most of
  the time has its noise floor as the median speed, so this adapts the
  threshold to the recording without a number per tracker.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mrisim.geometry.so3 import relative_angles_deg
from mrisim.motion.formats.quaternions import as_rotvec, compose
from mrisim.motion.formats.recording import as_rotations

__all__ = ["speeds", "smoothed_poses", "still_mask", "still_from_speeds", "centred_mean"]


def centred_mean(x: NDArray[np.float64], width: int) -> NDArray[np.float64]:
    """Centred moving average over ``width`` (odd) samples along axis 0, shrinking at the ends.

    Near the ends the window holds only the samples that exist, so that no
    sample is counted twice (edge padding would weigh the last one heavily).
    """
    n = x.shape[0]
    half = width // 2
    csum = np.concatenate([np.zeros((1, *x.shape[1:])), np.cumsum(x, axis=0)])
    idx = np.arange(n)
    lo, hi = np.maximum(idx - half, 0), np.minimum(idx + half + 1, n)
    count = (hi - lo).reshape(-1, *([1] * (x.ndim - 1)))
    if n <= width:
        return (csum[hi] - csum[lo]) / count
    # csum[hi] - csum[lo] with slices: the ends by index, the interior (hi - lo = width) shifted
    total = np.empty_like(x)
    total[:half] = csum[hi[:half]] - csum[0]
    total[half : n - half] = csum[width:] - csum[: n - width + 1]
    total[n - half :] = csum[n] - csum[lo[n - half :]]
    return total / count


def speeds(
    times_s: NDArray, rotations: NDArray, translations_mm: NDArray
) -> tuple[NDArray, NDArray]:
    """Angular (deg/s) and translational (mm/s) speed of each interval, shape (n - 1,)."""
    dt = np.diff(times_s)
    ang = relative_angles_deg(rotations[:-1], rotations[1:], assume_valid=True) / dt
    lin = np.linalg.norm(np.diff(translations_mm, axis=0), axis=1) / dt
    return ang, lin


def smoothed_poses(
    times_s: NDArray, rotations: NDArray, translations_mm: NDArray, smooth_s: float
) -> tuple[NDArray, NDArray]:
    """The poses averaged over a centred window of ``smooth_s`` (unchanged if it is one sample)."""
    period = float(np.median(np.diff(times_s))) if times_s.size > 1 else 1.0
    width = int(round(smooth_s / period)) | 1 if smooth_s > 0 else 1
    if width <= 1:
        return rotations, translations_mm
    base = as_rotations(rotations[0])
    rv = as_rotvec(compose(base.inv(), as_rotations(rotations)))
    rot = compose(base, Rotation.from_rotvec(centred_mean(rv, width))).as_matrix().reshape(-1, 3, 3)
    return rot, centred_mean(translations_mm, width)


def still_mask(
    times_s: NDArray,
    rotations: NDArray,
    translations_mm: NDArray,
    *,
    still_deg_per_s: float,
    still_mm_per_s: float,
    smooth_s: float = 0.0,
    noise_factor: float = 0.0,
) -> NDArray[np.bool_]:
    """True where both neighbouring intervals are below the (robust) speed thresholds."""
    t = np.asarray(times_s, dtype=np.float64)
    if t.size < 2:
        return np.ones(t.size, dtype=bool)
    rot, d = smoothed_poses(t, rotations, translations_mm, smooth_s)
    ang, lin = speeds(t, rot, d)
    return still_from_speeds(
        ang,
        lin,
        still_deg_per_s=still_deg_per_s,
        still_mm_per_s=still_mm_per_s,
        noise_factor=noise_factor,
    )


def still_from_speeds(
    ang: NDArray,
    lin: NDArray,
    *,
    still_deg_per_s: float,
    still_mm_per_s: float,
    noise_factor: float = 0.0,
) -> NDArray[np.bool_]:
    """:func:`still_mask` from the (smoothed) speeds of each interval, shape (n - 1,)."""
    still = np.ones(ang.size + 1, dtype=bool)
    ang_max = max(still_deg_per_s, noise_factor * float(np.median(ang)))
    lin_max = max(still_mm_per_s, noise_factor * float(np.median(lin)))
    fast = (ang >= ang_max) | (lin >= lin_max)
    still[:-1] &= ~fast
    still[1:] &= ~fast
    return still
