"""Static estimator: the least-squares pose of the newest sample alone."""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from mrisim.estimators.outliers import OutlierParams, gate_outliers
from mrisim.estimators.rigid_fit import rigid_fit
from mrisim.geometry.pose import Pose
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = ["StaticEstimator", "StaticParams", "static_fit", "least_squares_state"]


def least_squares_state(
    y: ArrayLike, observation_matrix: ArrayLike, *, weights: ArrayLike | None = None
) -> NDArray[np.float64] | None:
    """Linear least-squares state ``x`` (12,) of one sample, ignoring NaN rows.

    Parameters
    ----------
    y : array_like, shape (m,)
        Observation, NaN for missing entries.
    observation_matrix : array_like, shape (m, 12)
        ``B``.
    weights : array_like, shape (m,), optional
        Row weights (1/sigma) so that points and vectors of different noise
        levels are combined properly.

    Returns
    -------
    ndarray (12,) or None
        None when the measured rows do not determine ``x`` (rank < 12).
    """
    y = np.asarray(y, dtype=np.float64)
    b = np.asarray(observation_matrix, dtype=np.float64)
    ok = np.isfinite(y)
    if ok.sum() < b.shape[1]:
        return None
    w = np.ones_like(y) if weights is None else np.asarray(weights, dtype=np.float64)
    bw = b[ok] * w[ok, None]
    x, _, rank, _ = np.linalg.lstsq(bw, y[ok] * w[ok], rcond=None)
    if rank < b.shape[1]:
        return None
    return x


def static_fit(
    y: ArrayLike, observation_matrix: ArrayLike, *, weights: ArrayLike | None = None
) -> Pose | None:
    """Pose of one sample: linear least squares, then R projected to SO(3).

    This is the Kabsch-style estimate of the paper's static comparison. Returns
    None when the sample does not determine the pose (too many NaN entries).
    """
    x = least_squares_state(y, observation_matrix, weights=weights)
    return None if x is None else Pose.from_state_vector(x)


class StaticParams(OutlierParams):
    """Parameters of :class:`StaticEstimator`."""

    fit: Literal["affine", "rigid"] = Field(
        "affine",
        description="affine: the paper's fit of the 12 entries of [vec(R); d], R projected to "
        "SO(3); rigid: the 6-degree-of-freedom fit (weighted Horn/Kabsch, Gauss-Newton over "
        "missing entries), which stays determined when entries are missing",
    )


class StaticEstimator:
    """Per-sample least-squares pose, held until a usable sample arrives.

    Samples that do not determine the pose (dropouts) leave the previous
    estimate in place; before any usable sample the estimate is the reference.
    With ``fit: rigid`` each sample is fitted by
    :func:`~mrisim.estimators.rigid_fit.rigid_fit`; with ``outlier_sigma``
    its outlying points and vectors are removed first
    (:mod:`~mrisim.estimators.outliers`).
    """

    name = "static"
    Params = StaticParams

    def __init__(self, params: StaticParams | None = None, /, **overrides: object) -> None:
        self.params = StaticParams.build(params, **overrides)
        self._pose = Pose.identity()
        self._setup: TrackerSetup | None = None
        self._b: NDArray[np.float64] | None = None
        self._w: NDArray[np.float64] | None = None

    def reset(self, setup: TrackerSetup) -> None:
        """Store ``B`` and the row weights; forget the last pose."""
        self._setup = setup
        self._b = setup.observation_matrix
        self._w = 1.0 / setup.noise_sigma
        self._pose = Pose.identity()

    def update(self, sample: TrackerSample) -> None:
        """Fit the sample; keep the previous pose if it is unusable."""
        assert self._setup is not None, "reset() must be called first"
        pose = self._fit(np.asarray(sample.y, dtype=np.float64))
        if pose is not None:
            self._pose = pose

    def _fit(self, y: NDArray[np.float64]) -> Pose | None:
        setup, p = self._setup, self.params
        assert setup is not None
        fitted = None
        if p.outlier_sigma is not None:
            gated = gate_outliers(y, setup, p.outlier_sigma)
            y, fitted = gated.y, gated.fit
        if p.fit == "affine":
            return static_fit(y, self._b, weights=self._w)
        if fitted is None and p.outlier_sigma is None:
            fitted = rigid_fit(y, setup.points_mm, setup.vectors, setup.noise_sigma)
        return None if fitted is None else fitted.pose

    def predict(self, t_s: float) -> Pose:
        """The newest fit, whatever ``t_s``."""
        return self._pose
