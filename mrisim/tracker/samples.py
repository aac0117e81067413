"""What a tracker hands an estimator: its geometry and its samples.

The tracker sees N corresponding points and M orientation vectors rigidly
attached to the head, ``P(t) = R P0 + d 1^T`` and ``V(t) = R V0``. The
observation of one sample is ``y = [vec(P) column-major; vec(V) column-major]``
and depends linearly on the pose state ``x = [vec(R); d]`` through
:func:`observation_matrix` (``y = B x``). :class:`TrackerSetup` (the geometry,
noise level and period an estimator is reset with) and :class:`TrackerSample`
(one delivered sample) are the data half of the estimator contract; the
simulator that makes them is :mod:`mrisim.tracker.model`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "TrackerSetup",
    "TrackerSample",
    "observation_matrix",
    "geometry_problem",
    "condition_number",
    "default_points_mm",
    "default_vectors",
    "SIGMA_FLOOR",
    "MAX_CONDITION",
]


def default_points_mm() -> NDArray[np.float64]:
    """Four non-coplanar marker points (3 x 4, mm) about the head's centre."""
    return np.array(
        [
            [60.0, -30.0, -30.0, 0.0],
            [0.0, 52.0, -52.0, 0.0],
            [40.0, 40.0, 40.0, 100.0],
        ]
    )


def default_vectors() -> NDArray[np.float64]:
    """Two unit orientation vectors (3 x 2): the marker's x and z axes."""
    return np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])


def _read_only(a: ArrayLike) -> NDArray[np.float64]:
    """A read-only float copy: what estimators are handed must not be changed by one of them."""
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


def observation_matrix(points_mm: ArrayLike, vectors: ArrayLike) -> NDArray[np.float64]:
    """The tracker observation matrix ``B`` of ``y = B x``.

    Parameters
    ----------
    points_mm : array_like, shape (3, N)
        Reference points ``P0`` (mm).
    vectors : array_like, shape (3, M)
        Reference orientation vectors ``V0``; M may be 0.

    Returns
    -------
    ndarray, shape (3N + 3M, 12)
        ``[[kron(P0^T, I3), kron(1_N, I3)], [kron(V0^T, I3), 0]]``.
    """
    p0 = np.asarray(points_mm, dtype=np.float64).reshape(3, -1)
    v0 = np.asarray(vectors, dtype=np.float64).reshape(3, -1)
    eye = np.eye(3)
    top = np.hstack([np.kron(p0.T, eye), np.kron(np.ones((p0.shape[1], 1)), eye)])
    bottom = np.hstack([np.kron(v0.T, eye), np.zeros((3 * v0.shape[1], 3))])
    return np.vstack([top, bottom])


#: Smallest noise sigma an estimator is told (mm for points, the vectors' unit for vectors).
SIGMA_FLOOR = 1e-6

#: Largest condition number of the normalised ``B`` (:func:`condition_number`) that counts as
#: determining the pose. The fit ``x = B^+ y`` amplifies a relative error of the samples by up
#: to this factor, and tracker noise is about 1e-3 of the marker spread (0.1 mm over 100 mm):
#: above 1e3 the pose can be off by the order of itself. Points collinear or coplanar to within
#: a millimetre give such geometries; the presets and the default are below 4.
MAX_CONDITION = 1e3


def _normalised_singular_values(points_mm: ArrayLike, vectors: ArrayLike) -> NDArray[np.float64]:
    """Singular values of ``B`` for the points centred on their centroid and divided by their
    RMS distance from it, and the vectors scaled to unit length."""
    p = np.asarray(points_mm, dtype=np.float64).reshape(3, -1)
    v = np.asarray(vectors, dtype=np.float64).reshape(3, -1)
    q = p - p.mean(axis=1, keepdims=True) if p.shape[1] else p
    spread = float(np.sqrt(np.mean(np.sum(q**2, axis=0)))) if p.shape[1] else 0.0
    q = q / spread if spread > 0 else q
    lengths = np.linalg.norm(v, axis=0)
    u = v / np.where(lengths > 0, lengths, 1.0)
    return np.linalg.svd(observation_matrix(q, u), compute_uv=False)


def condition_number(points_mm: ArrayLike, vectors: ArrayLike) -> float:
    """The condition number of ``B`` for the normalised marker geometry; inf if rank deficient.

    The points are taken relative to their centroid and divided by their RMS
    distance from it, the vectors scaled to unit length, so the number
    depends on the shape of the geometry only, not on where it sits or its size.
    """
    singular = _normalised_singular_values(points_mm, vectors)
    return float(singular[0] / singular[-1]) if singular[-1] > singular[0] * 1e-12 else math.inf


def _affine_rank(points: NDArray[np.float64]) -> int:
    """0: one point (or identical ones), 1: collinear, 2: coplanar, 3: spanning 3D."""
    if points.shape[1] < 2:
        return 0
    centred = points - points.mean(axis=1, keepdims=True)
    scale = max(float(np.abs(points).max()), 1.0)
    return int(np.linalg.matrix_rank(centred, tol=1e-9 * scale))


def geometry_problem(points_mm: ArrayLike, vectors: ArrayLike) -> str | None:
    """Why marker points and vectors do not determine the pose, or None if they do.

    The observation model ``y = B x`` is linear in the 12 entries of ``[vec(R);
    d]``, so it determines the pose only if ``B`` has rank 12, and usefully only
    if its normalised condition number (:func:`condition_number`) is at most
    :data:`MAX_CONDITION` (above it the fit amplifies the tracker noise beyond use).
    """
    p = np.asarray(points_mm, dtype=np.float64).reshape(3, -1)
    v = np.asarray(vectors, dtype=np.float64).reshape(3, -1)
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
        return "a point or vector coordinate is not a finite number"
    if p.shape[1] + v.shape[1] == 0:
        return "there are no marker points and no orientation vectors"
    cond = condition_number(p, v)
    if math.isfinite(cond) and cond > MAX_CONDITION:
        return (
            f"the fit is ill-conditioned (condition number {cond:.2g} > {MAX_CONDITION:.0e}): "
            "the points are nearly collinear or coplanar, so the fit would amplify the "
            "tracker noise into errors as large as the pose itself; spread the points in 3D "
            "by more than a millimetre or two"
        )
    singular = _normalised_singular_values(p, v)
    rank = 12 if math.isfinite(cond) else int(np.sum(singular > singular[0] * 1e-12))
    if rank == 12:
        return None
    spread = ["all at one place", "collinear", "coplanar", "spread in 3D"][_affine_rank(p)]
    n_v = v.shape[1]
    v_rank = int(np.linalg.matrix_rank(v)) if n_v else 0
    return (
        f"the observation matrix B has rank {rank} of 12 ({p.shape[1]} points, {spread}; "
        f"{n_v} vectors spanning {v_rank} dimensions); use at least 4 non-coplanar points, "
        "or points and vectors that together span all three directions"
    )


@dataclass(frozen=True)
class TrackerSetup:
    """What an estimator is told before the first sample.

    Every array is read-only: one estimator cannot change what the next one
    sees.

    Attributes
    ----------
    points_mm : ndarray, shape (3, N)
        Reference points ``P0`` that the estimator must use (the first
        measurement by default, so its noise is part of the problem).
    vectors : ndarray, shape (3, M)
        Reference orientation vectors ``V0``.
    sigma_points_mm : float
        Noise standard deviation of each point coordinate (mm).
    sigma_vectors : float
        Noise standard deviation of each orientation-vector coordinate (in the
        vectors' own length unit).
    period_s : float
        Tracker sample period (s), nominal.
    latency_s : float
        Delay from a sample's time to its arrival (s), nominal.
    row_sigma : ndarray, shape (3N + 3M,), optional
        Per-row noise standard deviation of ``y`` when it differs from row to
        row within a point (anisotropic noise, :mod:`mrisim.tracker.noise`);
        default ``sigma_points_mm`` on point rows, ``sigma_vectors`` on vector
        rows. :attr:`noise_sigma` returns it.
    """

    points_mm: NDArray[np.float64]
    vectors: NDArray[np.float64]
    sigma_points_mm: float
    sigma_vectors: float
    period_s: float
    latency_s: float
    row_sigma: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "points_mm", _read_only(self.points_mm).reshape(3, -1))
        object.__setattr__(self, "vectors", _read_only(self.vectors).reshape(3, -1))
        if self.row_sigma is not None:
            object.__setattr__(self, "row_sigma", _read_only(self.row_sigma).reshape(-1))

    @property
    def n_points(self) -> int:
        """Number of points N."""
        return int(self.points_mm.shape[1])

    @property
    def n_vectors(self) -> int:
        """Number of orientation vectors M."""
        return int(self.vectors.shape[1])

    @cached_property
    def observation_matrix(self) -> NDArray[np.float64]:
        """``B`` of ``y = B x``, shape (3N + 3M, 12), read-only."""
        return _read_only(observation_matrix(self.points_mm, self.vectors))

    @cached_property
    def noise_sigma(self) -> NDArray[np.float64]:
        """Per-row noise standard deviation of ``y``, shape (3N + 3M,), read-only.

        At least :data:`SIGMA_FLOOR`: a noise-free tracker is described to the
        estimators as one with that much noise, so that their weights (1/sigma),
        covariances and bounds stay finite. The samples themselves are noise-free.
        """
        if self.row_sigma is not None:
            return _read_only(np.maximum(self.row_sigma, SIGMA_FLOOR))
        sigma = np.concatenate(
            [
                np.full(3 * self.n_points, self.sigma_points_mm),
                np.full(3 * self.n_vectors, self.sigma_vectors),
            ]
        )
        return _read_only(np.maximum(sigma, SIGMA_FLOOR))


@dataclass(frozen=True)
class TrackerSample:
    """One tracker measurement.

    Attributes
    ----------
    t_s : float
        The measurement's time stamp (s), on the tracker's clock: the time at
        which it was taken plus the clock offset (zero by default;
        ``docs/conventions.md``).
    arrival_s : float
        Time at which it reaches the estimator (s), on the scanner's clock
        (``t_s + latency`` by default).
    y : ndarray, shape (3N + 3M,)
        ``[vec(P); vec(V)]``; NaN marks a missing entry (a dropout). Read-only:
        every estimator is handed the same sample.
    """

    t_s: float
    arrival_s: float
    y: NDArray[np.float64] = field(repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "y", _read_only(self.y).reshape(-1))
