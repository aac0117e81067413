"""Scenario files: validated configuration, the one source of truth of a run.

A scenario is a YAML mapping validated by the pydantic models below; unknown
keys are rejected. :func:`load_scenario` turns any problem into a
:class:`~mrisim.errors.MrisimInputError` whose one-line message names the
file, the field and what is allowed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import Field, StrictBool, field_validator, model_validator

from mrisim.config import (
    FiniteFloat,
    Int,
    Label,
    NonNegativeFloat,
    PositiveFloat,
    StrictModel,
    load_yaml,
    require_unique,
    validate_model,
)
from mrisim.estimators.spec import EstimatorSpec
from mrisim.motion.components import MotionComponent, ReplayMotion
from mrisim.phantom.files import phantom_path
from mrisim.phantom.slice_profile import ProfileKind
from mrisim.recon.iterative import DEFAULT_MAX_ITERATIONS, DEFAULT_TOLERANCE
from mrisim.recon.spoke_correction import SHRINK_CHI2
from mrisim.tracker.spec import TrackerSpec

__all__ = [
    "Scenario",
    "ImageConfig",
    "AcquisitionConfig",
    "ReconConfig",
    "OutputConfig",
    "CoilsConfig",
    "ReacquireConfig",
    "RetrospectiveConfig",
    "MetricsConfig",
    "load_scenario",
    "parse_scenario",
]


class ImageConfig(StrictModel):
    """Image matrix and field of view."""

    n: Int = Field(256, ge=8, le=4096, description="matrix size N (N x N pixels), even")
    fov_mm: PositiveFloat = Field(
        250.0, ge=1.0, le=10000.0, description="square field of view (mm), 1 to 10000"
    )

    @field_validator("n")
    @classmethod
    def _even(cls, n: int) -> int:
        if n % 2:
            raise ValueError("must be even")
        return n


class CoilsConfig(StrictModel):
    """Receive coils fixed in the scanner frame (:mod:`mrisim.scanner.coils`)."""

    count: int = Field(8, ge=1, le=64, description="number of coils")
    model: Literal["birdcage", "uniform"] = Field(
        "birdcage", description="birdcage: rungs parallel to z on a circle; uniform: one coil of 1"
    )
    radius_mm: PositiveFloat = Field(180.0, description="radius of the rung circle (mm)")
    angle_offset_deg: FiniteFloat = Field(0.0, description="angle of rung 0 from +x (deg)")
    fit_radius_mm: PositiveFloat = Field(
        110.0, description="disk the plane-wave series is fitted on; the object stays inside (mm)"
    )
    harmonics: int = Field(
        4, ge=0, le=12, description="K: frequencies (p, q)/P with p^2 + q^2 <= (K + 1/2)^2"
    )
    period_mm: PositiveFloat | None = Field(
        None, description="P, the period of the series (mm); default 3 fit radii"
    )
    noise_correlation: float = Field(
        0.0, ge=0, lt=1, description="noise correlation of adjacent elements, in [0, 1)"
    )

    @model_validator(mode="after")
    def _consistent(self) -> CoilsConfig:
        if self.model == "uniform" and self.count != 1:
            raise ValueError("model uniform is one coil: count must be 1")
        if self.model == "birdcage" and not self.fit_radius_mm < self.radius_mm:
            raise ValueError(
                f"fit_radius_mm ({self.fit_radius_mm}) must be below radius_mm ({self.radius_mm})"
            )
        return self


class AcquisitionConfig(StrictModel):
    """Radial sampling and timing; receive coils and thermal noise."""

    n_spokes: Int = Field(402, ge=1, le=1_000_000, description="number of spokes")
    tr_ms: PositiveFloat = Field(
        5.0, le=1e5, description="time between spokes (ms): the spoiled gradient echo's TR"
    )
    flip_angle_deg: PositiveFloat = Field(
        15.0, le=180.0, description="flip angle (deg): sets the contrast of tissue phantoms"
    )
    te_ms: NonNegativeFloat = Field(
        2.0, le=1e4, description="echo time (ms): sets the contrast of tissue phantoms"
    )
    ordering: Literal["sequential", "golden", "tiny_golden"] = "golden"
    tiny_golden_n: Int = Field(
        5, ge=2, le=1000, description="N of the tiny golden angle 180/(phi+N-1) deg"
    )
    oversampling: Int = Field(2, ge=1, le=8, description="readout oversampling factor")
    physics: Literal["slice", "planar"] | None = Field(
        None, description="signal model: slice (default for 3D phantoms) or planar (default for 2D)"
    )
    slice_thickness_mm: PositiveFloat = Field(5.0, description="slice thickness (mm)")
    slice_position: FiniteFloat | str = Field(
        "slice1", description="slab centre: a named slice of the phantom or z in mm"
    )
    slice_profile: ProfileKind = Field("rectangular", description="slice profile")
    slice_time_bandwidth: FiniteFloat = Field(
        4.0, ge=2, le=64, description="windowed_sinc: time-bandwidth product"
    )
    coils: CoilsConfig | None = Field(None, description="receive coils; default one uniform coil")
    noise_sigma: NonNegativeFloat | None = Field(
        None, description="std of each real component of a k-space sample (intensity mm^2)"
    )
    snr: PositiveFloat | None = Field(
        None,
        description="image SNR that sets the noise (docs/conventions.md); not with noise_sigma",
    )
    noise_pairing: Literal["paired", "independent"] = Field(
        "paired", description="the same noise realisation for every estimator, or one each"
    )

    @model_validator(mode="after")
    def _one_noise_level(self) -> AcquisitionConfig:
        if self.noise_sigma is not None and self.snr is not None:
            raise ValueError("give noise_sigma or snr, not both")
        return self

    @property
    def has_noise(self) -> bool:
        """Whether thermal noise is added (an SNR, or a positive noise_sigma)."""
        return self.snr is not None or bool(self.noise_sigma)

    @property
    def has_coil_array(self) -> bool:
        """Whether the receive chain is a coil array (not the single uniform coil)."""
        return self.coils is not None and self.coils.model != "uniform"


class ReconConfig(StrictModel):
    """Reconstruction: one operator for the gold standard and every estimator.

    ``method`` defaults to ``adjoint``, and to ``cg`` (iterative least squares)
    when the scenario has a retrospective pass (:class:`Scenario`).
    """

    method: Literal["adjoint", "cg"] = "adjoint"
    density: Literal["ramp", "pipe_menon", "voronoi"] = "ramp"
    cg_iterations: Int = Field(
        DEFAULT_MAX_ITERATIONS, ge=1, le=500, description="most CG iterations"
    )
    cg_tolerance: PositiveFloat = Field(
        DEFAULT_TOLERANCE,
        lt=1.0,
        description="CG stops at this residual of the normal equations relative to its "
        "right-hand side",
    )
    tikhonov: NonNegativeFloat | None = Field(
        None,
        description="Tikhonov weight lambda of CG (image units; default 0 without thermal "
        "noise, 0.03 with it)",
    )
    coil_combination: Literal["sense", "rss"] = Field(
        "sense", description="SENSE with the reference maps, or root sum of squares"
    )


class ReacquireConfig(StrictModel):
    """Reacquire, at the end of the scan, the spokes whose estimated residual is too large."""

    threshold_deg: PositiveFloat | None = Field(
        1.0, description="reacquire a spoke whose residual rotation exceeds this (deg)"
    )
    threshold_mm: PositiveFloat | None = Field(
        1.0, description="reacquire a spoke whose residual translation exceeds this (mm)"
    )
    max_spokes: Int = Field(
        ge=1, le=1_000_000, description="at most this many spokes (the worst first)"
    )

    @model_validator(mode="after")
    def _a_threshold(self) -> ReacquireConfig:
        if self.threshold_deg is None and self.threshold_mm is None:
            raise ValueError("give threshold_deg, threshold_mm or both")
        return self


class RetrospectiveConfig(StrictModel):
    """Hybrid correction: re-estimate every spoke's pose after the scan, correct in recon."""

    enabled: StrictBool = Field(False, description="run the retrospective pass")
    smoother: Literal["estimator", "generic", "truth"] = Field(
        "estimator",
        description="each estimator's own smooth step where it has one, the generic one for "
        "all, or the true poses (a bound on what any smoother can give)",
    )
    generic_half_window_ms: NonNegativeFloat = Field(
        50.0, description="half-width of the generic smoother's local fit (ms)"
    )
    reacquire: ReacquireConfig | None = Field(None, description="reacquire the worst spokes")
    correction: Literal["shrink", "full"] = Field(
        "shrink",
        description="correct each spoke only by what the smoother's uncertainty supports, "
        "or by its whole residual",
    )
    shrink_chi2: PositiveFloat = Field(
        SHRINK_CHI2, description="m^2 of the residual below which a spoke is not corrected"
    )

    @model_validator(mode="after")
    def _reacquire_needs_enabled(self) -> RetrospectiveConfig:
        if self.reacquire is not None and not self.enabled:
            raise ValueError("reacquire needs enabled: true")
        return self


class OutputConfig(StrictModel):
    """Extra files a run writes beside results.h5 (``mrisim run --ismrmrd --nifti`` also), and
    whether results.h5 keeps every coil's k-space."""

    ismrmrd: bool = Field(
        False, description="ISMRMRD raw data: DIR/ismrmrd/gold.h5, DIR/ismrmrd/estimators/LABEL.h5"
    )
    nifti: bool = Field(
        False, description="NIfTI images: DIR/nifti/gold/, DIR/nifti/estimators/LABEL/"
    )
    coil_kspace: bool = Field(
        False,
        description="with coils, every coil's k-space in results.h5 (gold, estimators, "
        "reacquired spokes); off: with coils results.h5 has the images but no k-space",
    )


class MetricsConfig(StrictModel):
    """Where the images are scored."""

    mask: str | None = Field(
        None,
        description="object (the gold standard's support), none (the whole FOV), or a .npy "
        "file of an N x N boolean mask; default the phantom's (object for anatomical "
        "phantoms, none for the ACR ones)",
    )

    @field_validator("mask")
    @classmethod
    def _known(cls, mask: str | None) -> str | None:
        if mask is not None and mask not in ("object", "none") and not mask.endswith(".npy"):
            raise ValueError("must be object, none or a path to a .npy file")
        return mask

    def mask_file(self, base_dir: Path | None = None) -> Path | None:
        """The mask file (relative to ``base_dir``), or None for object and none."""
        if self.mask is None or self.mask in ("object", "none"):
            return None
        path = Path(self.mask).expanduser()
        return path if path.is_absolute() or base_dir is None else base_dir / path


class Scenario(StrictModel):
    """A complete simulation: phantom, sampling, motion, tracker and estimators."""

    name: Label = Field("scenario", description="label of the run (letters, digits, _ . + -)")
    seed: Int = Field(
        0, ge=0, lt=2**63, description="seed of the run's numpy Generator (0 to 2**63 - 1)"
    )
    phantom: str = Field("acr_slice1", description="phantom name or YAML path")
    image: ImageConfig = ImageConfig()
    acquisition: AcquisitionConfig = AcquisitionConfig()
    recon: ReconConfig = ReconConfig()
    motion: list[MotionComponent] = Field(default_factory=list)
    tracker: TrackerSpec = TrackerSpec()
    estimators: list[EstimatorSpec] = Field(min_length=1)
    output: OutputConfig = OutputConfig()
    retrospective: RetrospectiveConfig = RetrospectiveConfig()
    metrics: MetricsConfig = MetricsConfig()
    base_dir: Path | None = Field(None, exclude=True, description="folder of the scenario file")
    source: str | None = Field(None, exclude=True, description="scenario file, for messages")

    @model_validator(mode="before")
    @classmethod
    def _iterative_recon_with_hybrid(cls, data: Any) -> Any:
        """With ``retrospective.enabled`` and no ``recon.method``, the method is ``cg``."""
        if not isinstance(data, dict):
            return data
        retro, recon = data.get("retrospective"), data.get("recon")
        enabled = isinstance(retro, dict) and retro.get("enabled") is True
        if enabled and (recon is None or (isinstance(recon, dict) and "method" not in recon)):
            return {**data, "recon": {**(recon or {}), "method": "cg"}}
        return data

    @field_validator("estimators")
    @classmethod
    def _unique(cls, specs: list[EstimatorSpec]) -> list[EstimatorSpec]:
        require_unique([s.label for s in specs], "estimator names")
        return specs

    @property
    def duration_s(self) -> float:
        """Time of the last spoke (s); spoke s is acquired at s * TR."""
        return (self.acquisition.n_spokes - 1) * self.acquisition.tr_ms / 1e3

    def phantom_file(self) -> Path:
        """The phantom's file: a path relative to the scenario file, or a shipped name's file.

        Raises
        ------
        MrisimInputError
            If there is no such phantom.
        """
        ref = self.phantom
        if self.base_dir is not None and (ref.endswith((".yaml", ".yml")) or "/" in ref):
            candidate = self.base_dir / ref
            if candidate.exists():
                return phantom_path(candidate)
        return phantom_path(ref)

    def input_files(self) -> dict[str, Path]:
        """Every file the run reads, by the field naming it (``phantom``, ``motion[2].file``)."""
        files = {"phantom": self.phantom_file()}
        mask = self.metrics.mask_file(self.base_dir)
        if mask is not None:
            files["metrics.mask"] = mask
        for i, component in enumerate(self.motion):
            if isinstance(component, ReplayMotion):
                files[f"motion[{i}].file"] = component.resolve_path(self.base_dir)
        return files

    def resolved_yaml(self) -> str:
        """The scenario with every default filled in, as YAML."""
        return yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False)


def parse_scenario(
    data: Any, *, source: str = "<scenario>", base_dir: Path | None = None
) -> Scenario:
    """Validate a scenario mapping.

    Parameters
    ----------
    data : object
        The parsed YAML.
    source : str
        The file (or a description of where the mapping came from), for messages.
    base_dir : Path, optional
        The scenario file's folder: relative phantom and trace paths, and
        ``module:Class`` plug-in modules, are looked up there.

    Raises
    ------
    MrisimInputError
        One line naming ``source``, the field and what is allowed.
    """
    return validate_model(
        Scenario,
        data,
        source=source,
        what="scenario",
        extra={"base_dir": base_dir, "source": source},
        context={"base_dir": base_dir},
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file.

    Raises
    ------
    MrisimInputError
        If the file is missing, is not YAML, or fails validation.
    """
    path = Path(path)
    data = load_yaml(path, what="scenario")
    return parse_scenario(data, source=str(path), base_dir=path.resolve().parent)
