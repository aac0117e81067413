"""The scenario's ``tracker:`` block, :class:`TrackerSpec`, and the tracker models it makes.

The block is flat, units in the keys' names; its one nested block is
``calibration_error`` (:class:`CalibrationErrorSpec`). ``preset: NAME`` starts
from a preset (:mod:`mrisim.tracker.presets`). :meth:`TrackerSpec.to_config`
gives the :class:`~mrisim.tracker.model.TrackerConfig`; :func:`tracker_models`
converts the realistic-tracker keys into its
:class:`~mrisim.tracker.noise.NoiseModel`,
:class:`~mrisim.tracker.noise.OutlierModel`,
:class:`~mrisim.tracker.loss.OcclusionModel`,
:class:`~mrisim.tracker.timing.TimingModel` and
:class:`~mrisim.tracker.calibration.CalibrationError`.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator
from scipy.spatial.transform import Rotation

from mrisim.config import FiniteFloat, NonNegativeFloat, PositiveFloat, StrictModel
from mrisim.tracker.calibration import CalibrationError
from mrisim.tracker.loss import OcclusionModel
from mrisim.tracker.model import TrackerConfig
from mrisim.tracker.noise import NoiseModel, OutlierModel
from mrisim.tracker.presets import apply_preset
from mrisim.tracker.samples import default_points_mm, default_vectors, geometry_problem
from mrisim.tracker.timing import TimingModel

__all__ = [
    "TrackerSpec",
    "CalibrationErrorSpec",
    "tracker_models",
    "check_realism",
    "lever_arm_mm",
    "default_sigma_vectors",
]

#: A calibration error beyond this many degrees is a wrong calibration, not an error.
MAX_CALIBRATION_DEG = 30.0

Vector3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]


def lever_arm_mm(points_mm: np.ndarray) -> float:
    """The marker's lever arm: RMS distance of its points (3 x n, mm) from their centroid."""
    points = np.asarray(points_mm, dtype=np.float64).reshape(3, -1)
    offsets = points - points.mean(axis=1, keepdims=True)
    return float(np.sqrt(np.mean(np.sum(offsets**2, axis=0))))


def default_sigma_vectors(points_mm: np.ndarray, sigma_mm: float, vector_length: float) -> float:
    """``sigma_vectors`` when a scenario does not give it: ``sigma_mm`` over the lever arm.

    A marker that measures its points to ``sigma_mm`` knows its orientation to
    about ``sigma_mm / L`` radians, ``L`` its lever arm (:func:`lever_arm_mm`);
    an orientation vector of length ``vector_length`` then has that times its
    length of noise per coordinate. The default marker (4 points, L = 58.1 mm)
    at ``sigma_mm`` 0.1 gets 0.00172 on unit vectors, 0.1 degree.

    Raises
    ------
    ValueError
        A marker of coincident points (no lever arm): no default, give ``sigma_vectors``.
    """
    lever = lever_arm_mm(points_mm)
    if lever < 1e-9:
        raise ValueError(
            "sigma_vectors: the marker points coincide (no lever arm to derive a default "
            "from); give sigma_vectors"
        )
    return sigma_mm * vector_length / lever


class CalibrationErrorSpec(StrictModel):
    """``calibration_error: {rot_deg: [rx, ry, rz], translation_mm: [tx, ty, tz]}``."""

    rot_deg: Vector3 = Field(
        (0.0, 0.0, 0.0),
        description="rotation of the error, extrinsic x-y-z Euler angles (deg), each "
        f"within +-{MAX_CALIBRATION_DEG:g}",
    )
    translation_mm: Vector3 = Field((0.0, 0.0, 0.0), description="shift of the error (mm)")

    @field_validator("rot_deg")
    @classmethod
    def _small(cls, rot_deg: tuple[float, float, float]) -> tuple[float, float, float]:
        if max(abs(a) for a in rot_deg) > MAX_CALIBRATION_DEG:
            raise ValueError(f"each angle must be within +-{MAX_CALIBRATION_DEG:g} deg")
        return rot_deg

    def to_error(self) -> CalibrationError:
        """The :class:`CalibrationError` (identity when every value is 0)."""
        rot = Rotation.from_euler("xyz", self.rot_deg, degrees=True).as_matrix()
        if not any(self.rot_deg):
            rot = Rotation.identity().as_matrix()
        return CalibrationError(rotation=rot, translation_mm=list(self.translation_mm))


def check_realism(spec: TrackerSpec) -> None:
    """Cross-key rules; ValueError (one line, naming the key) when one is broken."""
    if spec.correlated_fraction is not None and spec.noise_correlation_ms == 0:
        raise ValueError("correlated_fraction: needs noise_correlation_ms > 0")


def tracker_models(spec: TrackerSpec) -> dict[str, Any]:
    """The keyword arguments of :class:`~mrisim.tracker.model.TrackerConfig` for these keys."""
    frame = Rotation.from_euler("xyz", spec.frame_rot_deg, degrees=True).as_matrix()
    if not any(spec.frame_rot_deg):
        frame = Rotation.identity().as_matrix()
    fraction = 0.5 if spec.correlated_fraction is None else spec.correlated_fraction
    return {
        "noise": NoiseModel(
            correlation_s=spec.noise_correlation_ms / 1e3,
            correlated_fraction=fraction,
            anisotropy=tuple(spec.noise_anisotropy),
            frame_rotation=frame,
        ),
        "outliers": OutlierModel(
            probability=spec.outlier_probability,
            magnitude_mm=spec.outlier_mm,
            magnitude_vectors=spec.outlier_vectors,
        ),
        "occlusions": OcclusionModel(
            rate_hz=spec.occlusion_rate_hz, mean_duration_s=spec.occlusion_ms / 1e3
        ),
        "timing": TimingModel(
            sample_jitter_s=spec.sample_jitter_ms / 1e3,
            latency_jitter_s=spec.latency_jitter_ms / 1e3,
            clock_offset_s=spec.clock_offset_ms / 1e3,
        ),
        "calibration": spec.calibration_error.to_error(),
    }


class TrackerSpec(StrictModel):
    """Tracker geometry, noise and timing as a scenario states them.

    ``preset: NAME`` starts from ``trackers/NAME.yaml`` (:mod:`mrisim.tracker.presets`);
    the block's other keys override the preset's. The keys after ``reference``
    model a real tracker (:mod:`mrisim.tracker.spec`); all are off by default.
    """

    preset: str | None = Field(None, description="a tracker preset (trackers/NAME.yaml)")

    points_mm: list[tuple[FiniteFloat, FiniteFloat, FiniteFloat]] | None = Field(
        None,
        max_length=1000,
        description="marker points [x, y, z] (mm) at the reference pose; default 4 points",
    )
    vectors: list[tuple[FiniteFloat, FiniteFloat, FiniteFloat]] | None = Field(
        None,
        max_length=1000,
        description="orientation-vector directions [x, y, z]; default the x and z axes",
    )
    vector_length: PositiveFloat = Field(
        1.0, le=1e4, description="length the vectors are scaled to"
    )
    sigma_mm: NonNegativeFloat = Field(
        0.1, le=1e3, description="noise sigma of each point coordinate (mm)"
    )
    sigma_vectors: NonNegativeFloat | None = Field(
        None,
        le=1e3,
        description="noise sigma of each vector coordinate; default sigma_mm * "
        "vector_length / the marker's lever arm (RMS distance of its points from their centroid)",
    )
    period_ms: PositiveFloat | None = Field(
        None, le=1e6, description="sample period (ms); default one TR"
    )
    latency_ms: NonNegativeFloat | None = Field(
        None, le=1e6, description="delivery delay (ms); default one TR"
    )
    dropout_probability: NonNegativeFloat = Field(0.0, lt=1, description="chance an entry is NaN")
    reference: Literal["first_measurement", "geometry"] = "first_measurement"
    noise_correlation_ms: NonNegativeFloat = Field(
        0.0, description="correlation time of the autoregressive noise part (ms); 0 = white"
    )
    correlated_fraction: float | None = Field(
        None, ge=0, le=1, description="share of the noise variance that is correlated; 0.5"
    )
    noise_anisotropy: tuple[PositiveFloat, PositiveFloat, PositiveFloat] = Field(
        (1.0, 1.0, 1.0), description="relative noise along the tracker's own x, y, z axes"
    )
    frame_rot_deg: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = Field(
        (0.0, 0.0, 0.0), description="the tracker axes' orientation in the scanner frame (deg)"
    )
    outlier_probability: float = Field(
        0.0, ge=0, lt=1, description="chance a point (or vector) of a sample is an outlier"
    )
    outlier_mm: NonNegativeFloat = Field(5.0, description="displacement of an outlying point")
    outlier_vectors: NonNegativeFloat = Field(
        0.0, description="displacement of an outlying vector (vector unit); 0 = none"
    )
    occlusion_rate_hz: NonNegativeFloat = Field(
        0.0, description="occlusion bursts per second of visible time"
    )
    occlusion_ms: PositiveFloat = Field(200.0, description="mean length of a burst (ms)")
    sample_jitter_ms: NonNegativeFloat = Field(
        0.0, description="sigma of the sample times about k * period (ms)"
    )
    latency_jitter_ms: NonNegativeFloat = Field(0.0, description="sigma of the latency (ms)")
    clock_offset_ms: FiniteFloat = Field(0.0, description="tracker clock minus scanner clock")
    calibration_error: CalibrationErrorSpec = Field(
        CalibrationErrorSpec(), description="tracker-to-scanner cross-calibration error"
    )

    @model_validator(mode="before")
    @classmethod
    def _expand_preset(cls, data: Any) -> Any:
        return apply_preset(data)

    @model_validator(mode="after")
    def _realism_rules(self) -> TrackerSpec:
        check_realism(self)
        return self

    @field_validator("vectors")
    @classmethod
    def _nonzero(cls, v: list | None) -> list | None:
        if v is not None and any(np.linalg.norm(x) == 0 for x in v):
            raise ValueError("orientation vectors must be non-zero")
        return v

    @model_validator(mode="after")
    def _determines_the_pose(self) -> TrackerSpec:
        problem = geometry_problem(*self.geometry())
        if problem is not None:
            raise ValueError(f"the tracker geometry does not determine the pose: {problem}")
        self.to_config(1.0)  # and everything else converts
        return self

    def geometry(self) -> tuple[np.ndarray, np.ndarray]:
        """The marker points (3 x N, mm) and orientation vectors (3 x M, scaled) at the
        reference pose."""
        points = default_points_mm() if self.points_mm is None else np.array(self.points_mm).T
        if self.vectors is None:
            vecs = default_vectors()
        else:
            vecs = np.array(self.vectors, dtype=np.float64).T.reshape(3, -1)
        if vecs.size:
            vecs = vecs / np.linalg.norm(vecs, axis=0) * self.vector_length
        return points.reshape(3, -1), vecs.reshape(3, -1)

    def resolved_sigma_vectors(self) -> float:
        """``sigma_vectors``, or its default (:func:`default_sigma_vectors`)."""
        if self.sigma_vectors is not None:
            return self.sigma_vectors
        points, vecs = self.geometry()
        if not vecs.size:  # no vectors: it applies to nothing (kept as it was)
            return self.sigma_mm
        return default_sigma_vectors(points, self.sigma_mm, self.vector_length)

    def to_config(self, tr_ms: float) -> TrackerConfig:
        """The :class:`TrackerConfig` for a sequence with this TR."""
        points, vecs = self.geometry()
        return TrackerConfig(
            points_mm=points,
            vectors=vecs,
            sigma_points_mm=self.sigma_mm,
            sigma_vectors=self.resolved_sigma_vectors(),
            period_s=(tr_ms if self.period_ms is None else self.period_ms) / 1e3,
            latency_s=(tr_ms if self.latency_ms is None else self.latency_ms) / 1e3,
            dropout_probability=self.dropout_probability,
            reference=self.reference,
            **tracker_models(self),
        )
