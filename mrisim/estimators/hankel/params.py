"""Parameters of the Hankel estimator (a light module: no numba import)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, StrictBool, field_validator, model_validator

from mrisim.config import Int, PositiveFloat
from mrisim.estimators.hankel.options import ActiveOptions, AdmmOptions, IpmOptions, SolverOptions
from mrisim.estimators.outliers import OutlierParams

__all__ = ["HankelParams", "SOLVER_NAMES"]

#: The window solvers, by name (the keys of :data:`~mrisim.estimators.hankel.window.SOLVERS`).
SOLVER_NAMES = ("active", "admm", "ipm")


class HankelParams(OutlierParams):
    """Parameters of :class:`~mrisim.estimators.hankel.estimator.HankelEstimator`.

    The solvers' settings are nested, one model per solver
    (:mod:`~mrisim.estimators.hankel.options`): ``{window: 30, admm: {rho: 10}}``.
    """

    window: Int = Field(
        30, ge=2, description="w: past sample periods in the window (even; w + 1 samples)"
    )
    eps_sigma: PositiveFloat | None = Field(
        None,
        description="box half-width in units of each row's noise sigma; 1 unless eps_mm is given",
    )
    eps_mm: PositiveFloat | None = Field(
        None,
        description="absolute box half-width for every row (mm for point rows, the vectors' "
        "own unit for vector rows), instead of eps_sigma",
    )
    warm_start: StrictBool = Field(True, description="start each window from the previous one")
    max_horizon: Int | None = Field(
        None, gt=0, description="cap on the horizon h (sample periods); default window // 2"
    )
    observations: Literal["auto", "measured", "rigid"] = Field(
        "auto",
        description="what enters the window: measured, the samples as measured (the paper); "
        "rigid, each sample replaced by the observation of its rigid fit (B x_rigid, its missing "
        "entries left missing), so the window holds the rigid fit's six parameters; auto "
        "(default), rigid where the 12-parameter fit is exactly determined (as many rows as "
        "parameters: one marker point and three axes) and measured otherwise",
    )
    solver: Literal[SOLVER_NAMES] = Field("active", description="window solver")
    active: ActiveOptions = Field(ActiveOptions(), description="settings of the active-set solver")
    admm: AdmmOptions = Field(
        AdmmOptions(), description="settings of the ADMM (cold starts and fallback)"
    )
    ipm: IpmOptions = Field(IpmOptions(), description="settings of the interior-point solver")

    @model_validator(mode="before")
    @classmethod
    def _one_box_width(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        if data.get("eps_sigma") is not None and data.get("eps_mm") is not None:
            raise ValueError("give eps_sigma or eps_mm, not both")
        if data.get("eps_mm") is None and data.get("eps_sigma") is None:
            data = {**data, "eps_sigma": 1.0}
        return data

    @field_validator("window")
    @classmethod
    def _even(cls, window: int) -> int:
        if window % 2:
            raise ValueError("must be even")
        return window

    @property
    def solver_options(self) -> SolverOptions:
        """The three solvers' settings as one :class:`SolverOptions`."""
        return SolverOptions(active=self.active, admm=self.admm, ipm=self.ipm)
