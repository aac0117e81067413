"""The scenario's realistic-tracker keys, turned into the tracker's models.

The keys live in the scenario's ``tracker:`` block
(:class:`mrisim.scenario.TrackerSpec`, flat, units in their names); this
module holds the one nested block, ``calibration_error``, and the
conversion of the keys into :class:`~mrisim.tracker.noise.NoiseModel`,
:class:`~mrisim.tracker.noise.OutlierModel`,
:class:`~mrisim.tracker.loss.OcclusionModel`,
:class:`~mrisim.tracker.timing.TimingModel` and
:class:`~mrisim.tracker.calibration.CalibrationError` for
:class:`~mrisim.tracker.model.TrackerConfig`.
"""

from __future__ import annotations

from typing import Any, Protocol

from pydantic import Field, field_validator
from scipy.spatial.transform import Rotation

from mrisim.config import FiniteFloat, StrictModel
from mrisim.tracker.calibration import CalibrationError
from mrisim.tracker.loss import OcclusionModel
from mrisim.tracker.noise import NoiseModel, OutlierModel
from mrisim.tracker.timing import TimingModel

__all__ = ["CalibrationErrorSpec", "RealismKeys", "tracker_models", "check_realism"]

#: A calibration error beyond this many degrees is a wrong calibration, not an error.
MAX_CALIBRATION_DEG = 30.0

Vector3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]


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


class RealismKeys(Protocol):
    """The realistic-tracker keys of :class:`mrisim.scenario.TrackerSpec`."""

    noise_correlation_ms: float
    correlated_fraction: float | None
    noise_anisotropy: tuple[float, float, float]
    frame_rot_deg: tuple[float, float, float]
    outlier_probability: float
    outlier_mm: float
    outlier_vectors: float
    occlusion_rate_hz: float
    occlusion_ms: float
    sample_jitter_ms: float
    latency_jitter_ms: float
    clock_offset_ms: float
    calibration_error: CalibrationErrorSpec


def check_realism(spec: RealismKeys) -> None:
    """Cross-key rules; ValueError (one line, naming the key) when one is broken."""
    if spec.correlated_fraction is not None and spec.noise_correlation_ms == 0:
        raise ValueError("correlated_fraction: needs noise_correlation_ms > 0")


def tracker_models(spec: RealismKeys) -> dict[str, Any]:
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
