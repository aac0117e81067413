"""When a tracker sample is taken, what time stamp it carries, and when it arrives.

Two clocks (``docs/conventions.md``, "Tracker timing"):

- the **scanner clock**, on which spokes are acquired and ``predict(t)`` is
  asked, and on which ``TrackerSample.arrival_s`` is given (the feeding rule,
  :mod:`mrisim.estimators.feed`, compares arrivals with spoke times);
- the **tracker clock**, which stamps ``TrackerSample.t_s``:
  ``tracker time = scanner time + clock_offset_s``.

Sample ``k`` is taken at scanner time ``k T + j_k`` (``T`` the period, ``j_k``
the sample-time jitter, Gaussian, cut at a third of a period either side so
that the samples stay in order; ``j_0 = 0``: the reference sample is taken at
t = 0), stamped ``k T + j_k + clock_offset_s`` and delivered at
``max(a_(k-1), k T + j_k + L + l_k)`` (``L`` the latency, ``l_k`` its
jitter, Gaussian, cut so that the latency is never negative): the link is
first in, first out, so a sample never overtakes the one before it and
arrivals never decrease. The estimators see the time stamps, never the true
sample times; with a clock offset they extrapolate from the wrong times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["TimingModel", "SampleTimes", "sample_times"]

#: Sample-time jitter is cut at this fraction of a period either side.
JITTER_LIMIT = 1.0 / 3.0


@dataclass(frozen=True)
class TimingModel:
    """Imperfect timing of a tracker (all in s).

    Attributes
    ----------
    sample_jitter_s : float
        Standard deviation of a sample's time about its nominal ``k T``
        (cut at a third of a period).
    latency_jitter_s : float
        Standard deviation of a sample's latency about the nominal latency
        (cut at zero latency).
    clock_offset_s : float
        Tracker clock minus scanner clock.
    """

    sample_jitter_s: float = 0.0
    latency_jitter_s: float = 0.0
    clock_offset_s: float = 0.0


@dataclass(frozen=True)
class SampleTimes:
    """The times of a run's samples.

    Attributes
    ----------
    taken_s : ndarray, shape (n,)
        When each sample was taken, scanner clock (where the truth is evaluated).
    stamp_s : ndarray, shape (n,)
        Its time stamp, tracker clock (``TrackerSample.t_s``).
    arrival_s : ndarray, shape (n,)
        When it reaches the estimator, scanner clock; non-decreasing.
    """

    taken_s: NDArray[np.float64]
    stamp_s: NDArray[np.float64]
    arrival_s: NDArray[np.float64]


def sample_times(
    n_samples: int,
    period_s: float,
    latency_s: float,
    timing: TimingModel,
    rng: np.random.Generator,
) -> SampleTimes:
    """Taken, stamped and arrival times of ``n_samples`` samples.

    Draws from ``rng`` only what is switched on: first the sample-time
    jitter (``n_samples`` normals), then the latency jitter (``n_samples``).
    With no jitter and no offset the times are exactly ``k T`` and
    ``k T + L``, as computed before these models existed.
    """
    nominal = np.arange(n_samples) * period_s
    taken = nominal
    if timing.sample_jitter_s > 0:
        limit = JITTER_LIMIT * period_s
        jitter = np.clip(rng.standard_normal(n_samples) * timing.sample_jitter_s, -limit, limit)
        jitter[:1] = 0.0
        taken = nominal + jitter
    if timing.latency_jitter_s > 0:
        latency = np.maximum(
            latency_s + rng.standard_normal(n_samples) * timing.latency_jitter_s, 0.0
        )
        arrival = np.maximum.accumulate(taken + latency)
    else:
        arrival = taken + latency_s
    stamp = taken + timing.clock_offset_s if timing.clock_offset_s else taken
    return SampleTimes(taken_s=taken, stamp_s=stamp, arrival_s=arrival)
