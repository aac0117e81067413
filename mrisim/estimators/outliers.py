"""Outlier gating shared by the built-in estimators: ``outlier_sigma``.

A point or an orientation vector of one sample is an outlier when one of its
coordinates lies more than ``outlier_sigma`` of its row's sigma from the rigid
fit (:mod:`~mrisim.estimators.rigid_fit`) of the sample's other points and
vectors. The gate works on one sample at a time: it fits the whole sample,
and while a normalised residual ``|r_i| / sigma_i`` exceeds the threshold it
refits the sample without each point and vector in turn, takes the one whose
removal leaves the others fitting best (the smallest largest normalised
residual), removes it if it lies more than the threshold from that fit, and
starts again. Leaving each one out matters: a displaced point pulls the fit of
the whole sample towards itself, so that the largest residual, or even the
largest residual against the fit of the others, can be a well-measured
point's; only without the outlier do the others agree. Removing stops where
the rest would no longer determine the pose. The cleaned sample then goes to
the estimator's own method, which copes with missing entries. A clean sample
costs one fit; a suspect one a fit per point and vector more.

Gating on the sample's own residuals, rather than on a filter's innovation,
never locks a filter out: a fast movement that a filter lags behind moves
every point alike and leaves the rigid residuals small, whereas a single
mis-detected marker does not fit the others. A rigid jump of the whole
sample is not an outlier to this gate.

The threshold must exceed the residuals of a clean sample, which with the
reference geometry taken from the first noisy sample (the default) carry that
sample's noise too; docs/estimators.md gives the false-rejection rates
measured for the default tracker. ``null`` (the default of every built-in)
switches the gate off.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from mrisim.config import PositiveFloat
from mrisim.estimators.params import EstimatorParams
from mrisim.estimators.rigid_fit import RigidFit, rigid_fit, rigid_residuals
from mrisim.tracker.samples import TrackerSetup

__all__ = ["OutlierParams", "gate_outliers", "GatedSample"]


class OutlierParams(EstimatorParams):
    """The gating threshold every built-in estimator with tracker input takes."""

    outlier_sigma: PositiveFloat | None = Field(
        None,
        description="treat a point or vector as missing when a coordinate lies more than "
        "this many of its sigmas from the sample's rigid fit; null = off (the paper's "
        "methods take every sample as it comes)",
    )


class GatedSample:
    """A sample after the gate: its cleaned entries and their rigid fit.

    Attributes
    ----------
    y : ndarray, shape (m,)
        The sample with the outlying points and vectors set to NaN (a new
        array when any was removed, else the input).
    fit : RigidFit or None
        The rigid fit of ``y`` (None when undetermined).
    rejected : int
        Points and vectors removed.
    """

    __slots__ = ("y", "fit", "rejected")

    def __init__(self, y: NDArray[np.float64], fit: RigidFit | None, rejected: int) -> None:
        self.y, self.fit, self.rejected = y, fit, rejected


def gate_outliers(y: NDArray[np.float64], setup: TrackerSetup, threshold: float) -> GatedSample:
    """Remove the points and vectors of ``y`` that do not fit the others (module docstring).

    Parameters
    ----------
    y : ndarray, shape (3N + 3M,)
        One sample, NaN for missing entries (not modified).
    setup : TrackerSetup
        Reference geometry and per-row sigma.
    threshold : float
        ``outlier_sigma``: the largest allowed ``|r_i| / sigma_i``.
    """
    sigma = setup.noise_sigma
    points, vectors = setup.points_mm, setup.vectors
    fit = rigid_fit(y, points, vectors, sigma)
    rejected = 0
    while fit is not None and np.nanmax(np.abs(fit.residual) / sigma) > threshold:
        best: tuple[float, float, NDArray[np.float64], RigidFit] | None = None
        for item in range(y.size // 3):
            rows = slice(3 * item, 3 * item + 3)
            if not np.isfinite(y[rows]).any():
                continue
            trial = np.array(y, dtype=np.float64)
            trial[rows] = np.nan
            others = rigid_fit(trial, points, vectors, sigma)
            if others is None:
                continue
            misfit = float(np.nanmax(np.abs(others.residual) / sigma))
            if best is None or misfit < best[0]:
                apart = rigid_residuals(others.pose, y, points, vectors)[rows] / sigma[rows]
                best = (misfit, float(np.nanmax(np.abs(apart))), trial, others)
        if best is None or best[1] <= threshold:
            break
        y, fit, rejected = best[2], best[3], rejected + 1
    return GatedSample(y, fit, rejected)
