"""Parameters of the Kalman filters (a light module: no filterpy import)."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, field_validator, model_validator

from mrisim.config import FiniteFloat, NonNegativeFloat, PositiveFloat
from mrisim.estimators.outliers import OutlierParams

__all__ = ["ChartParams", "UkfParams", "KalmanCvParams", "ImmParams", "AdaptiveCvParams"]

_TWO_DEG_RAD2 = math.radians(2.0) ** 2


class ChartParams(OutlierParams):
    """What both filters share: the prior on the pose, the re-centring threshold, the gate."""

    initial_rotation_var_rad2: PositiveFloat = Field(
        _TWO_DEG_RAD2,
        le=10.0,
        description="prior variance of each rotation-vector component (rad^2), at most 10",
    )
    initial_translation_var_mm2: PositiveFloat = Field(
        4.0, le=1e6, description="prior variance of each translation component (mm^2)"
    )
    recentre_deg: NonNegativeFloat | None = Field(
        10.0,
        le=90.0,
        description="fold the rotation into the chart's reference beyond this angle (deg, "
        "0..90); 0 after every update, null never (the paper's parametrisation)",
    )

    @property
    def recentre_rad(self) -> float:
        """The re-centring threshold in rad (inf for never)."""
        return math.inf if self.recentre_deg is None else math.radians(self.recentre_deg)


class UkfParams(ChartParams):
    """Parameters of :class:`~mrisim.estimators.filters.ukf.UkfEstimator`."""

    nu: PositiveFloat = Field(
        1e-4,
        le=10.0,
        description="random-walk variance per sample period (rad^2 and mm^2), at most 10",
    )
    nu_rotation_rad2: PositiveFloat | None = Field(
        None,
        le=10.0,
        description="random-walk variance of the rotation vector per period; default nu",
    )
    nu_translation_mm2: PositiveFloat | None = Field(
        None,
        le=1e6,
        description="random-walk variance of the translation per period; default nu",
    )
    alpha: PositiveFloat = Field(0.1, description="Merwe sigma-point spread")
    beta: NonNegativeFloat = Field(2.0, description="Merwe prior-distribution weight")
    kappa: FiniteFloat = Field(0.0, description="Merwe secondary scaling, > -6")

    @field_validator("kappa")
    @classmethod
    def _kappa_above_minus_state(cls, kappa: float) -> float:
        if kappa <= -6:
            raise ValueError("must be > -6 (the state dimension is 6)")
        return kappa

    @property
    def nu_per_axis(self) -> list[float]:
        """Random-walk variances of ``[w (3) rad^2; d (3) mm^2]`` per period."""
        rot = self.nu if self.nu_rotation_rad2 is None else self.nu_rotation_rad2
        tr = self.nu if self.nu_translation_mm2 is None else self.nu_translation_mm2
        return [rot] * 3 + [tr] * 3


class KalmanCvParams(ChartParams):
    """Parameters of :class:`~mrisim.estimators.filters.kalman_cv.KalmanCvEstimator`."""

    accel_psd_rotation_rad2_s3: PositiveFloat = Field(
        1e-3, le=1e6, description="spectral density of the white angular acceleration (rad^2/s^3)"
    )
    accel_psd_translation_mm2_s3: PositiveFloat = Field(
        10.0, le=1e10, description="spectral density of the white linear acceleration (mm^2/s^3)"
    )
    initial_rotation_rate_var_rad2_s2: PositiveFloat = Field(
        math.radians(5.0) ** 2,
        le=1e4,
        description="prior variance of each angular-rate component ((rad/s)^2)",
    )
    initial_translation_rate_var_mm2_s2: PositiveFloat = Field(
        25.0, le=1e8, description="prior variance of each velocity component ((mm/s)^2)"
    )
    fit: Literal["affine", "rigid"] = Field(
        "affine",
        description="the static fit each sample is reduced to: affine, the 12-parameter fit "
        "where a sample is complete and the rigid fit where entries are missing (where the "
        "12-parameter fit is nearly determined); rigid, the rigid fit everywhere",
    )


ImmModel = Literal["still", "cv", "ca"]


class ImmParams(KalmanCvParams):
    """Parameters of :class:`~mrisim.estimators.filters.imm.ImmEstimator`.

    The constant-velocity model's spectral densities, the priors,
    ``recentre_deg`` and ``outlier_sigma`` are those of ``kalman_cv``; ``fit``
    defaults to the rigid fit (the rigid observation model).
    """

    fit: Literal["affine", "rigid"] = Field(
        "rigid",
        description="the fit each sample is reduced to: rigid (default), the 6-degree-of-freedom "
        "fit on the rigid observation model; affine, the 12-parameter fit of complete samples",
    )

    models: list[ImmModel] = Field(
        ["still", "cv"],
        min_length=2,
        description="the IMM's models: still (random walk), cv (constant velocity), ca "
        "(constant acceleration); each at most once, still first",
    )
    still_psd_rotation_rad2_s: PositiveFloat = Field(
        1e-8,
        le=1e3,
        description="random-walk spectral density of the still model's rotation (rad^2/s)",
    )
    still_psd_translation_mm2_s: PositiveFloat = Field(
        1e-3,
        le=1e6,
        description="random-walk spectral density of the still model's translation (mm^2/s)",
    )
    still_psd_scaling: Literal["noise", "absolute"] = Field(
        "noise",
        description="noise: the still densities are those of a tracker with the paper's noise "
        "(0.1 mm on points, 0.01 on vectors), scaled with the tracker's own noise (the ratio of "
        "the static fit's variances on the same geometry); absolute: used as given",
    )
    jerk_psd_rotation_rad2_s5: PositiveFloat = Field(
        1.0, le=1e10, description="white angular-jerk spectral density of the ca model (rad^2/s^5)"
    )
    jerk_psd_translation_mm2_s5: PositiveFloat = Field(
        1e4, le=1e14, description="white linear-jerk spectral density of the ca model (mm^2/s^5)"
    )
    initial_rotation_accel_var_rad2_s4: PositiveFloat = Field(
        1.0,
        le=1e8,
        description="ca model: prior variance of each angular-acceleration component ((rad/s^2)^2)",
    )
    initial_translation_accel_var_mm2_s4: PositiveFloat = Field(
        1e4,
        le=1e12,
        description="ca model: prior variance of each linear-acceleration component ((mm/s^2)^2)",
    )
    still_dwell_s: PositiveFloat = Field(
        5.0, le=1e6, description="mean time the head stays still before it moves (s)"
    )
    moving_dwell_s: PositiveFloat = Field(
        1.0, le=1e6, description="mean time a movement model stays in force (s)"
    )
    initial_still_probability: FiniteFloat = Field(
        0.9, gt=0.0, lt=1.0, description="probability of the still model at the first sample"
    )

    @field_validator("models")
    @classmethod
    def _models_once_still_first(cls, models: list[str]) -> list[str]:
        if len(set(models)) != len(models):
            raise ValueError("each model at most once")
        if "still" not in models or "cv" not in models:
            raise ValueError("the models are still, cv and optionally ca")
        order = ["still", "cv", "ca"]
        return sorted(models, key=order.index)


class AdaptiveCvParams(KalmanCvParams):
    """Parameters of :class:`~mrisim.estimators.filters.adaptive.AdaptiveCvEstimator`.

    ``accel_psd_*`` are the spectral densities at the first sample; the
    filter then estimates them from its innovations within the bounds below.
    ``fit`` defaults to the rigid fit (the rigid observation model).
    """

    fit: Literal["affine", "rigid"] = Field(
        "rigid",
        description="the fit each sample is reduced to: rigid (default), the 6-degree-of-freedom "
        "fit on the rigid observation model; affine, the 12-parameter fit of complete samples",
    )

    adapt_time_s: PositiveFloat = Field(
        1.0, le=1e4, description="forgetting time of the innovation covariance matching (s)"
    )
    match_horizon_s: PositiveFloat = Field(
        0.2, le=10.0, description="span of the prediction whose error is matched (s)"
    )
    min_accel_psd_rotation_rad2_s3: PositiveFloat = Field(
        1e-6,
        le=1e6,
        description="lower bound of the estimated angular-acceleration density (rad^2/s^3)",
    )
    max_accel_psd_rotation_rad2_s3: PositiveFloat = Field(
        10.0,
        le=1e8,
        description="upper bound of the estimated angular-acceleration density (rad^2/s^3)",
    )
    min_accel_psd_translation_mm2_s3: PositiveFloat = Field(
        1e-2,
        le=1e10,
        description="lower bound of the estimated linear-acceleration density (mm^2/s^3)",
    )
    max_accel_psd_translation_mm2_s3: PositiveFloat = Field(
        1e5,
        le=1e12,
        description="upper bound of the estimated linear-acceleration density (mm^2/s^3)",
    )

    @model_validator(mode="after")
    def _bounds_ordered(self) -> AdaptiveCvParams:
        for part in ("rotation_rad2_s3", "translation_mm2_s3"):
            lo = getattr(self, f"min_accel_psd_{part}")
            hi = getattr(self, f"max_accel_psd_{part}")
            if lo > hi:
                raise ValueError(f"min_accel_psd_{part} must not exceed max_accel_psd_{part}")
        return self
