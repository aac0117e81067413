"""Parameters of the identified-model predictor (a light module: no numba import)."""

from __future__ import annotations

from pydantic import Field

from mrisim.config import Int, PositiveFloat
from mrisim.estimators.hankel.params import HankelParams

__all__ = ["HankelKalmanParams"]


class HankelKalmanParams(HankelParams):
    """Parameters of :class:`~mrisim.estimators.hankel.identified.HankelKalmanEstimator`.

    The window and its solver are the Hankel estimator's; the fields below
    choose the realisation of the denoised window and its Kalman predictor.
    """

    max_order: Int = Field(
        3, ge=1, le=12, description="largest order n of the realised state-space model"
    )
    order_tol: PositiveFloat = Field(
        1e-4,
        lt=1.0,
        description="keep the singular values of the denoised window's Hankel matrix above "
        "this fraction of the largest (the realisation's order, at most max_order)",
    )
    block_rows: Int | None = Field(
        None, ge=2, description="block rows of the realisation's Hankel matrix; default w // 2"
    )
    guard_probability: PositiveFloat | None = Field(
        0.999,
        lt=1.0,
        description="fall back to the Hankel inpainting where the model's one-step prediction "
        "lies beyond this chi-square quantile of its covariance from the inpainted sample; "
        "null never",
    )
    process_noise_floor: PositiveFloat = Field(
        1e-12,
        le=1.0,
        description="added to the diagonal of the identified state noise (state units^2)",
    )
