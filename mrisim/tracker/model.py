"""Tracker model: ground truth to noisy, delayed, possibly missing samples.

The tracker sees N corresponding points and M orientation vectors rigidly
attached to the head, ``P(t) = R P0 + d 1^T`` and ``V(t) = R V0``, with additive
Gaussian noise, at a fixed sample period, delivered after a latency. The
observation of one sample is ``y = [vec(P) column-major; vec(V) column-major]``
and depends linearly on the pose state ``x = [vec(R); d]`` through
:func:`~mrisim.tracker.samples.observation_matrix` (``y = B x``). What the
simulator hands the estimators, :class:`~mrisim.tracker.samples.TrackerSetup`
and :class:`~mrisim.tracker.samples.TrackerSample`, is in
:mod:`mrisim.tracker.samples`; the scenario's ``tracker:`` block that builds a
:class:`TrackerConfig` is :class:`mrisim.tracker.spec.TrackerSpec`.

Real trackers are less ideal; :class:`TrackerConfig` adds, each off by
default (the paper's ideal tracker):

- correlated and anisotropic noise, and outliers (:mod:`mrisim.tracker.noise`);
- missing entries and occlusion bursts of whole samples (:mod:`mrisim.tracker.loss`);
- sample-time jitter, latency jitter and a clock offset (:mod:`mrisim.tracker.timing`);
- a cross-calibration error (:mod:`mrisim.tracker.calibration`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from mrisim.geometry.pose import RigidMotion
from mrisim.tracker.calibration import CalibrationError
from mrisim.tracker.loss import OcclusionModel, dropout_mask, occlusion_mask
from mrisim.tracker.noise import (
    NoiseModel,
    OutlierModel,
    correlated_unit_noise,
    outlier_offsets,
)
from mrisim.tracker.samples import (
    TrackerSample,
    TrackerSetup,
    default_points_mm,
    default_vectors,
)
from mrisim.tracker.timing import TimingModel, sample_times

__all__ = [
    "TrackerConfig",
    "reported_observations",
    "simulate_tracking",
]


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker geometry and noise, in the units the names say.

    Attributes
    ----------
    points_mm : ndarray, shape (3, N)
        Marker points at the reference pose (mm).
    vectors : ndarray, shape (3, M)
        Orientation vectors at the reference pose (any length).
    sigma_points_mm : float
        Noise on each point coordinate (mm).
    sigma_vectors : float
        Noise on each vector coordinate.
    period_s : float
        Sample period (s).
    latency_s : float
        Delivery delay (s).
    dropout_probability : float
        Probability that one sample's entry is missing (NaN), independently.
    reference : {"first_measurement", "geometry"}
        ``P0, V0`` handed to the estimators: the first (noisy) measurement, as
        in the paper, or the known geometry (as the tracker reports it at the
        reference pose, without noise).
    noise : NoiseModel
        Correlation and anisotropy of the noise (default white, isotropic).
    outliers : OutlierModel
        Single-frame mis-detections of points or vectors (default none).
    occlusions : OcclusionModel
        Bursts of whole missing samples (default none).
    timing : TimingModel
        Sample-time jitter, latency jitter, clock offset (default none).
    calibration : CalibrationError
        Tracker-to-scanner cross-calibration error (default none).
    """

    points_mm: NDArray[np.float64] = field(default_factory=default_points_mm)
    vectors: NDArray[np.float64] = field(default_factory=default_vectors)
    sigma_points_mm: float = 0.1
    sigma_vectors: float = 0.1
    period_s: float = 0.005
    latency_s: float = 0.005
    dropout_probability: float = 0.0
    reference: Literal["first_measurement", "geometry"] = "first_measurement"
    noise: NoiseModel = field(default_factory=NoiseModel)
    outliers: OutlierModel = field(default_factory=OutlierModel)
    occlusions: OcclusionModel = field(default_factory=OcclusionModel)
    timing: TimingModel = field(default_factory=TimingModel)
    calibration: CalibrationError = field(default_factory=CalibrationError)

    def row_sigma(self) -> NDArray[np.float64]:
        """Per-row noise standard deviation of ``y`` (the total: white, correlated, anisotropic)."""
        n_points = np.asarray(self.points_mm).reshape(3, -1).shape[1]
        n_vectors = np.asarray(self.vectors).reshape(3, -1).shape[1]
        scale = self.noise.coordinate_scale()
        return np.concatenate(
            [
                np.tile(scale * self.sigma_points_mm, n_points),
                np.tile(scale * self.sigma_vectors, n_vectors),
            ]
        )


def reported_observations(
    rotations: NDArray[np.float64], translations_mm: NDArray[np.float64], config: TrackerConfig
) -> NDArray[np.float64]:
    """Noise-free samples ``y`` (n, 3N + 3M) of poses as the tracker reports them.

    ``[vec(E(R P0 + d)); vec(E_R R V0)]`` with ``E`` the calibration error
    (``B x`` exactly when there is none).
    """
    p0 = np.asarray(config.points_mm, dtype=np.float64).reshape(3, -1)
    v0 = np.asarray(config.vectors, dtype=np.float64).reshape(3, -1)
    n = rotations.shape[0]
    points = np.einsum("nij,jk->nik", rotations, p0) + translations_mm[:, :, None]  # (n, 3, N)
    vecs = np.einsum("nij,jk->nik", rotations, v0)  # (n, 3, M)
    points, vecs = points.transpose(0, 2, 1), vecs.transpose(0, 2, 1)  # (n, N, 3), (n, M, 3)
    if not config.calibration.is_identity:
        points = config.calibration.report_points(points)
        vecs = config.calibration.report_vectors(vecs)
    return np.concatenate([points.reshape(n, -1), vecs.reshape(n, -1)], axis=1)


def _measurement_noise(
    white: NDArray[np.float64],
    taken_s: NDArray[np.float64],
    config: TrackerConfig,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """The noise of every sample, (n, 3N + 3M), from the white draw ``white``.

    White, isotropic noise (the default) is ``white * sigma``, as it always
    was; otherwise the correlated part is drawn (after the dropouts) and
    the mix is rotated from the tracker's frame (:mod:`mrisim.tracker.noise`).
    """
    p_size = np.asarray(config.points_mm).size
    v_size = np.asarray(config.vectors).size
    sigma = np.concatenate(
        [np.full(p_size, config.sigma_points_mm), np.full(v_size, config.sigma_vectors)]
    )
    model = config.noise
    if not model.correlated and model.isotropic and np.array_equal(model.frame_rotation, np.eye(3)):
        return white * sigma
    unit = white
    if model.correlated:
        f = model.correlated_fraction
        ou = correlated_unit_noise(taken_s, white.shape[1], model.correlation_s, rng)
        unit = np.sqrt(1.0 - f) * white + np.sqrt(f) * ou
    n = unit.shape[0]
    rotated = unit.reshape(n, -1, 3) @ model.axes_matrix.T  # per 3-vector: A diag(a) e
    return rotated.reshape(n, -1) * sigma


def simulate_tracking(
    motion: RigidMotion,
    config: TrackerConfig,
    duration_s: float,
    rng: np.random.Generator,
) -> tuple[TrackerSetup, list[TrackerSample]]:
    """Sample the tracker over ``[0, duration_s]``.

    Parameters
    ----------
    motion : RigidMotion
        Ground truth (:class:`~mrisim.geometry.pose.RigidMotion`, e.g. a
        :class:`mrisim.motion.model.Motion`).
    config : TrackerConfig
        Geometry, noise and timing.
    duration_s : float
        Samples are taken at ``0, period, 2 period, ...`` up to and including
        ``duration_s``.
    rng : numpy.random.Generator
        Source of the noise and dropouts.

    Returns
    -------
    setup : TrackerSetup
        Reference geometry (the first measurement by default) and noise levels.
    samples : list of TrackerSample
        In time order. The first sample (t = 0) never has dropouts, since it
        may serve as the reference.
    """
    p0 = np.asarray(config.points_mm, dtype=np.float64).reshape(3, -1)
    v0 = np.asarray(config.vectors, dtype=np.float64).reshape(3, -1)
    n_samples = int(np.floor(duration_s / config.period_s + 1e-9)) + 1
    n_rows = p0.size + v0.size
    # Draws, in this order: white noise, dropouts, then (only what is switched
    # on) sample and latency jitter, correlated noise, outliers, occlusions. The
    # ideal tracker draws what it always drew, and switching a fault on leaves
    # the white noise and the dropouts of the same seed as they were.
    white = rng.standard_normal((n_samples, n_rows))
    missing = (
        dropout_mask(white.shape, config.dropout_probability, rng)
        if (config.dropout_probability > 0)
        else None
    )
    times = sample_times(n_samples, config.period_s, config.latency_s, config.timing, rng)
    rot, d = motion.rotations_translations(times.taken_s)
    clean = reported_observations(rot, d, config)
    y = clean + _measurement_noise(white, times.taken_s, config, rng)
    if config.outliers.active:
        offsets, _ = outlier_offsets(config.outliers, n_samples, p0.shape[1], v0.shape[1], rng)
        y = y + offsets
    if missing is not None:
        y[missing] = np.nan
    if config.occlusions.active:
        y[occlusion_mask(times.taken_s, config.occlusions, rng)] = np.nan
    if config.reference == "first_measurement":
        ref_p = y[0, : p0.size].reshape(-1, 3).T
        ref_v = y[0, p0.size :].reshape(-1, 3).T
    elif config.calibration.is_identity:
        ref_p, ref_v = p0, v0
    else:  # the geometry as the tracker reports it at the reference pose
        ref_p = config.calibration.report_points(p0.T).T
        ref_v = config.calibration.report_vectors(v0.T).T
    row_sigma = config.row_sigma()
    setup = TrackerSetup(
        points_mm=ref_p,
        vectors=ref_v,
        sigma_points_mm=config.sigma_points_mm,
        sigma_vectors=config.sigma_vectors,
        period_s=config.period_s,
        latency_s=config.latency_s,
        row_sigma=None if config.noise.isotropic else row_sigma,
    )
    samples = [
        TrackerSample(t_s=float(t), arrival_s=float(a), y=y[i])
        for i, (t, a) in enumerate(zip(times.stamp_s, times.arrival_s, strict=True))
    ]
    return setup, samples
