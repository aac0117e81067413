"""Missing tracker data: entries that drop out, and occlusion bursts of whole samples.

- **Dropouts**: each entry of a sample is missing (NaN) with a fixed
  probability, independently.
- **Occlusion bursts**: the marker leaves the camera's view, and whole
  samples are missing for a while. Bursts start as a Poisson process of rate
  ``rate_hz`` over the time the tracker sees the marker and last an
  exponentially distributed time of mean ``mean_duration_s``; every sample
  taken during a burst is missing entirely (all NaN, still delivered, as a
  real tracker delivers an invalid frame). The fraction of samples lost is
  ``r D / (1 + r D)``.

The first sample, the estimators' default reference, is never missing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["OcclusionModel", "dropout_mask", "occlusion_mask"]


@dataclass(frozen=True)
class OcclusionModel:
    """Bursts of whole missing samples.

    Attributes
    ----------
    rate_hz : float
        Bursts per second of visible time; 0 = none.
    mean_duration_s : float
        Mean length of a burst (s), exponentially distributed.
    """

    rate_hz: float = 0.0
    mean_duration_s: float = 0.2

    @property
    def active(self) -> bool:
        """Whether bursts can occur."""
        return self.rate_hz > 0 and self.mean_duration_s > 0


def dropout_mask(
    shape: tuple[int, int], probability: float, rng: np.random.Generator
) -> NDArray[np.bool_]:
    """Missing entries, each with ``probability`` (one uniform draw per entry); none in row 0."""
    missing = rng.random(shape) < probability
    missing[0] = False
    return missing


def occlusion_mask(
    taken_s: NDArray[np.float64], model: OcclusionModel, rng: np.random.Generator
) -> NDArray[np.bool_]:
    """Which samples (taken at ``taken_s``, scanner clock) fall in a burst.

    Draws, in turn, the visible time before each burst and the burst's
    length (two exponentials a burst) until the bursts pass the last sample.
    """
    occluded = np.zeros(taken_s.size, dtype=bool)
    if taken_s.size == 0:
        return occluded
    end = float(taken_s[-1])
    t = float(taken_s[0])
    while True:
        start = t + rng.exponential(1.0 / model.rate_hz)
        if start > end:
            return occluded
        t = start + rng.exponential(model.mean_duration_s)
        occluded |= (taken_s >= start) & (taken_s < t)
