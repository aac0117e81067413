"""Tracker measurement noise beyond white Gaussian: correlated, anisotropic, and outliers.

The noise of one sample is drawn per 3-vector (each point, each orientation
vector) in the tracker's own frame and rotated into the frame the estimators
see:

    n = A diag(a) e,        e = sqrt(1 - f) w + sqrt(f) u,

with ``A`` the tracker axes in the scanner frame (``frame_rotation``), ``a``
the relative noise along the tracker's x, y and z axes (``anisotropy``; a
camera is usually worse along its line of sight, its z), ``w`` white and ``u``
a unit-variance first-order autoregressive (Ornstein-Uhlenbeck) process of
correlation time ``tau``: ``u_k = r_k u_(k-1) + sqrt(1 - r_k^2) g_k`` with
``r_k = exp(-(t_k - t_(k-1)) / tau)``, so that ``corr(u_k, u_j) =
exp(-|t_k - t_j| / tau)`` for any sample times. ``f`` is the fraction of the
variance that is correlated. The noise is then scaled by the row's sigma
(``sigma_points_mm`` or ``sigma_vectors``). With the defaults (``tau = 0``,
``a = 1``, ``A = I``) it is the white noise of the paper, drawn and added
exactly as before.

An outlier (:class:`OutlierModel`) displaces one point (or one vector) of one
sample by a fixed distance in a uniformly random direction: a marker
mis-detected for one frame. The first sample, the estimators' default
reference, never has one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["NoiseModel", "OutlierModel", "correlated_unit_noise", "outlier_offsets"]


def _identity() -> NDArray[np.float64]:
    return np.eye(3)


@dataclass(frozen=True)
class NoiseModel:
    """Temporal correlation and anisotropy of the tracker noise.

    Attributes
    ----------
    correlation_s : float
        Correlation time ``tau`` (s) of the autoregressive part; 0 = white noise.
    correlated_fraction : float
        Fraction ``f`` of each coordinate's noise variance that is correlated,
        in [0, 1] (used when ``correlation_s > 0``).
    anisotropy : tuple of float
        Relative noise ``a`` along the tracker's own x, y, z axes (> 0); the
        sigma of a coordinate along tracker axis j is ``a_j`` times the row's
        sigma.
    frame_rotation : ndarray, shape (3, 3)
        ``A``: the tracker's axes (columns) in the scanner frame.
    """

    correlation_s: float = 0.0
    correlated_fraction: float = 0.5
    anisotropy: tuple[float, float, float] = (1.0, 1.0, 1.0)
    frame_rotation: NDArray[np.float64] = field(default_factory=_identity)

    @property
    def correlated(self) -> bool:
        """Whether part of the noise is autoregressive."""
        return self.correlation_s > 0 and self.correlated_fraction > 0

    @property
    def isotropic(self) -> bool:
        """Whether the noise is the same along every axis (``a = 1``)."""
        return all(a == 1.0 for a in self.anisotropy)

    @property
    def axes_matrix(self) -> NDArray[np.float64]:
        """``A diag(a)``: maps unit noise in the tracker frame to the scanner frame."""
        return np.asarray(self.frame_rotation, dtype=np.float64) @ np.diag(self.anisotropy)

    def coordinate_scale(self) -> NDArray[np.float64]:
        """Standard deviation of each scanner-frame coordinate per unit sigma, shape (3,).

        ``sqrt(sum_j A_ij^2 a_j^2)``: 1 for isotropic noise.
        """
        return np.sqrt((self.axes_matrix**2).sum(axis=1))


def correlated_unit_noise(
    times_s: NDArray[np.float64], n_rows: int, correlation_s: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Unit-variance Ornstein-Uhlenbeck noise at ``times_s``, shape (n, n_rows).

    Stationary from the first sample: ``u_0 ~ N(0, 1)``, then
    ``u_k = r_k u_(k-1) + sqrt(1 - r_k^2) g_k``, ``r_k = exp(-dt_k / tau)``:
    exact for any (also irregular) sample times.
    """
    g = rng.standard_normal((times_s.size, n_rows))
    u = np.empty_like(g)
    if times_s.size == 0:
        return u
    r = np.exp(-np.diff(times_s) / correlation_s)
    s = np.sqrt(1.0 - r**2)
    u[0] = g[0]
    for k in range(1, times_s.size):
        u[k] = r[k - 1] * u[k - 1] + s[k - 1] * g[k]
    return u


@dataclass(frozen=True)
class OutlierModel:
    """Single-frame mis-detections of a point or vector.

    Attributes
    ----------
    probability : float
        Chance that one point (or vector, when ``vectors > 0``) of one sample
        is an outlier, independently, in [0, 1).
    magnitude_mm : float
        How far an outlying point is displaced (mm), in a random direction.
    magnitude_vectors : float
        How far an outlying orientation vector is displaced (in the vectors'
        unit); 0 = vectors have no outliers.
    """

    probability: float = 0.0
    magnitude_mm: float = 5.0
    magnitude_vectors: float = 0.0

    @property
    def active(self) -> bool:
        """Whether any outlier can occur."""
        return self.probability > 0 and (self.magnitude_mm > 0 or self.magnitude_vectors > 0)


def outlier_offsets(
    model: OutlierModel, n_samples: int, n_points: int, n_vectors: int, rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Displacements of the outlying points and vectors, and which they are.

    Returns
    -------
    offsets : ndarray, shape (n_samples, 3 N + 3 M)
        Added to the samples (zero where there is no outlier).
    hit : ndarray of bool, shape (n_samples, N + M)
        Which point (first N) or vector (last M) of which sample is an outlier.
        The first sample has none.
    """
    n_items = n_points + n_vectors
    hit = rng.random((n_samples, n_items)) < model.probability
    direction = rng.standard_normal((n_samples, n_items, 3))
    direction /= np.linalg.norm(direction, axis=2, keepdims=True)
    magnitude = np.array([model.magnitude_mm] * n_points + [model.magnitude_vectors] * n_vectors)
    hit &= magnitude[None, :] > 0
    hit[:1] = False
    offsets = direction * (hit * magnitude[None, :])[:, :, None]
    return offsets.reshape(n_samples, -1), hit
