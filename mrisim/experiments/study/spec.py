"""The study file: its models, its variants, loading and validation.

A study names traces (motion components, as in a scenario), reference
estimators (plain :class:`~mrisim.estimators.EstimatorSpec`, run once) and
sweeps (an estimator, one of its parameters and the values it takes, in the
grid-value syntax of :func:`mrisim.config.expand_values`). Every reference and
every value of a sweep is one :class:`EstimatorVariant`, run on every trace;
its results are keyed by ``(trace, label, value)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationInfo, field_validator, model_validator

from mrisim.config import (
    GridValues,
    Int,
    Label,
    NonNegativeFloat,
    PositiveFloat,
    StrictModel,
    load_yaml,
    require_unique,
    validate_model,
)
from mrisim.estimators import EstimatorSpec, build_estimator
from mrisim.experiments.deprecation import warn_deprecated
from mrisim.motion.components import MotionComponent
from mrisim.output import study_output_dir
from mrisim.tracker.model import TrackerConfig
from mrisim.tracker.spec import TrackerSpec

__all__ = [
    "StudySpec",
    "StudyTrace",
    "EstimatorSweep",
    "CriteriaSpec",
    "EstimatorVariant",
    "VariantKey",
    "ResultKey",
    "study_variants",
    "match_value",
    "MAX_SAMPLES",
    "short_number",
    "load_study",
    "parse_study",
]

MAX_SAMPLES = 2_000_000

#: A variant's key: its label and its swept value (None for a reference).
VariantKey = tuple[str, int | float | None]
#: A result's key: the trace's name, the variant's label and its value.
ResultKey = tuple[str, str, int | float | None]


class StudyTrace(StrictModel):
    """One ground-truth trace: a name and motion components (as in a scenario)."""

    name: Label = Field(description="label in the results and file names")
    description: str | None = Field(None, description="one line for the figures and README")
    motion: list[MotionComponent] = Field(default_factory=list)


class CriteriaSpec(StrictModel):
    """Thresholds of the MFT and of the convergence time."""

    still_deg_per_s: PositiveFloat = Field(
        0.01, description="true angular speed below which the head counts as still (deg/s)"
    )
    still_mm_per_s: PositiveFloat = Field(
        0.01, description="true translational speed below which it counts as still (mm/s)"
    )
    speed_smooth_s: NonNegativeFloat = Field(
        0.0, description="centred moving average of the poses before the speeds (s); 0: none"
    )
    noise_floor_factor: NonNegativeFloat = Field(
        0.0, description="raise each speed threshold to this times its median speed; 0: off"
    )
    min_still_s: NonNegativeFloat = Field(
        3.0, description="still runs shorter than this belong to the movement (s)"
    )
    settle_s: NonNegativeFloat = Field(2.0, description="excluded from the MFT after a movement")
    warmup_s: NonNegativeFloat = Field(3.0, description="excluded from the MFT at the start (s)")
    convergence_tol_mm: PositiveFloat = Field(0.2, description="translation tolerance (mm)")
    convergence_tol_deg: PositiveFloat = Field(0.2, description="rotation tolerance (deg)")
    convergence_smooth_s: NonNegativeFloat = Field(
        1.0, description="centred moving average of the error before the test (s)"
    )


class EstimatorSweep(StrictModel):
    """One estimator swept over one of its parameters.

    The study file writes the estimator's keys beside the sweep's::

        {estimator: kalman_cv, name: kcv, params: {...}, param: ..., values: [...]}

    (``kind:`` is accepted for ``estimator:``); ``estimator:`` may also be a
    full estimator mapping ``{kind, name, params}``.
    """

    estimator: EstimatorSpec = Field(description="the estimator with its fixed parameters")
    param: str = Field(min_length=1, description="constructor keyword that is swept")
    values: GridValues = Field(description="the swept values: numbers, unique")
    predict_every: Int | None = Field(
        None, ge=1, description="this sweep's prediction stride; default the study's"
    )

    @model_validator(mode="before")
    @classmethod
    def _estimator_keys_beside(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        data = dict(data)
        if "estimator" not in data and "kind" in data:
            data["estimator"] = data.pop("kind")
        if isinstance(data.get("estimator"), str):
            spec: dict[str, Any] = {"kind": data["estimator"]}
            for key in ("name", "params"):
                if key in data:
                    spec[key] = data.pop(key)
            data["estimator"] = spec
        return data

    @field_validator("values")
    @classmethod
    def _unique_numbers(cls, values: list[Any]) -> list[Any]:
        for j, v in enumerate(values):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"[{j}]: {v!r} is not a finite number")
        for j, v in enumerate(values):
            if match_value(v, values[:j]) is not None:
                raise ValueError(f"[{j}]: {v!r} is repeated; the values must be unique")
        return values

    @property
    def label(self) -> str:
        """The name in the results."""
        return self.estimator.label


class StudySpec(StrictModel):
    """A validated study file."""

    name: Label = Field("study", description="label; default output mrisim-runs/NAME")
    seed: Int = Field(0, ge=0, lt=2**63, description="seed of the motion and tracker noise")
    duration_s: PositiveFloat = Field(description="length of every trace (s)")
    sample_period_ms: PositiveFloat | None = Field(
        None, description="deprecated: tracker.period_ms", exclude=True
    )
    latency_ms: NonNegativeFloat | None = Field(
        None, description="deprecated: tracker.latency_ms", exclude=True
    )
    tracker: TrackerSpec = TrackerSpec()
    traces: list[StudyTrace] = Field(min_length=1)
    references: list[EstimatorSpec] = Field(
        default_factory=lambda: [EstimatorSpec.model_validate("static")],
        description="estimators run once, without a swept parameter",
    )
    sweeps: list[EstimatorSweep] = Field(default_factory=list)
    tracking_plots: dict[str, list[int | float]] = Field(
        default_factory=dict, description="sweep label -> values plotted against time"
    )
    criteria: CriteriaSpec = CriteriaSpec()
    predict_every: Int = Field(
        1,
        ge=1,
        description="predict and score every n-th sample time (the estimators get every sample)",
    )
    output: str | None = Field(None, description="output folder, relative to the study file")
    base_dir: Path | None = Field(None, exclude=True)
    source: str | None = Field(None, exclude=True)

    @model_validator(mode="before")
    @classmethod
    def _old_timing_spelling(cls, data: Any, info: ValidationInfo) -> Any:
        """``sample_period_ms`` / ``latency_ms`` at the top level: moved into ``tracker``."""
        if not isinstance(data, dict):
            return data
        old = [k for k in ("sample_period_ms", "latency_ms") if k in data]
        if not old:
            return data
        data = dict(data)
        block = data.get("tracker")
        block = dict(block) if isinstance(block, dict) else ({} if block is None else block)
        if not isinstance(block, dict):
            return data
        source = (info.context or {}).get("source", "<study>")
        for key, new in (("sample_period_ms", "period_ms"), ("latency_ms", "latency_ms")):
            if key not in data:
                continue
            warn_deprecated(source, key, f"tracker.{new}")
            if new in block:
                raise ValueError(
                    f"{key}: give it once, as tracker.{new} ({key} is its old spelling)"
                )
            block[new] = data[key]
        data["tracker"] = block
        return data

    @field_validator("tracker")
    @classmethod
    def _timed_tracker(cls, spec: TrackerSpec) -> TrackerSpec:
        if spec.period_ms is None:
            raise ValueError("period_ms: required (the tracker's sample period = 'spoke' time, ms)")
        jittered = [
            k
            for k in ("sample_jitter_ms", "latency_jitter_ms", "clock_offset_ms")
            if getattr(spec, k)
        ]
        if jittered:
            raise ValueError(
                f"{jittered[0]}: not supported in a tracking study (its samples are scored at "
                "their own time stamps); use a scenario or a robustness study"
            )
        return spec

    @field_validator("traces")
    @classmethod
    def _unique_traces(cls, traces: list[StudyTrace]) -> list[StudyTrace]:
        require_unique([t.name for t in traces], "trace names")
        return traces

    @model_validator(mode="after")
    def _not_too_many_samples(self) -> StudySpec:
        n_samples = self.duration_s / self.period_s
        if n_samples > MAX_SAMPLES:
            raise ValueError(
                f"tracker.period_ms: duration_s / period gives {n_samples:.0f} samples; "
                f"allowed: <= {MAX_SAMPLES}"
            )
        return self

    @field_validator("sweeps")
    @classmethod
    def _unique_labels(
        cls, sweeps: list[EstimatorSweep], info: ValidationInfo
    ) -> list[EstimatorSweep]:
        labels = [r.label for r in info.data.get("references", [])] + [s.label for s in sweeps]
        require_unique(labels, "estimator labels (references and sweeps)", hint="give one a name")
        return sweeps

    @field_validator("tracking_plots")
    @classmethod
    def _plots_in_sweeps(cls, plots: dict, info: ValidationInfo) -> dict:
        sweeps = {s.label: s for s in info.data.get("sweeps", [])}
        for label, values in plots.items():
            if label not in sweeps:
                raise ValueError(f"{label!r} is not a sweep; allowed: {', '.join(sweeps)}")
            for v in values:
                if match_value(v, sweeps[label].values) is None:
                    raise ValueError(
                        f"{label}: {v} is not one of the swept values {sweeps[label].values}"
                    )
        return plots

    @property
    def period_ms(self) -> float:
        """Sample period (ms): ``tracker.period_ms``."""
        assert self.tracker.period_ms is not None  # the validator requires it
        return self.tracker.period_ms

    @property
    def period_s(self) -> float:
        """Sample period (s)."""
        return self.period_ms / 1e3

    @property
    def latency_s(self) -> float:
        """Delivery delay (s): ``tracker.latency_ms``, one period by default."""
        latency_ms = self.tracker.latency_ms
        return self.period_s if latency_ms is None else latency_ms / 1e3

    def tracker_config(self) -> TrackerConfig:
        """The tracker with the study's period and latency."""
        config = self.tracker.to_config(self.period_ms)
        return replace(config, period_s=self.period_s, latency_s=self.latency_s)

    def output_dir(self) -> Path:
        """Where the results go: ``output`` relative to the study file, else mrisim-runs/NAME."""
        return study_output_dir(self.name, self.output, self.base_dir)

    def sweep(self, label: str) -> EstimatorSweep:
        """The sweep with this label."""
        return next(s for s in self.sweeps if s.label == label)


def match_value(value: float, values: Sequence[float]) -> int | None:
    """Index of the first of ``values`` equal to ``value`` to 1e-9 relative, else None."""
    for i, v in enumerate(values):
        if math.isclose(float(value), float(v), rel_tol=1e-9, abs_tol=0.0):
            return i
    return None


def short_number(value: float) -> str:
    """A value as a short label: ``10``, ``1e-8``, ``0.003``."""
    if isinstance(value, int):
        return str(value)
    if value > 0 and math.isclose(math.log10(value), round(math.log10(value)), abs_tol=1e-9):
        return f"1e{round(math.log10(value)):d}"
    return f"{value:.3g}"


# --------------------------------------------------------------------------- variants


@dataclass(frozen=True)
class EstimatorVariant:
    """One estimator configuration of a study: a reference, or one value of a sweep.

    Attributes
    ----------
    estimator : EstimatorSpec
        What is built: kind, label and every parameter (the swept one set).
    param : str
        Swept keyword, "" for a reference.
    value : int, float or None
        Its value as the study file gives it, None for a reference.
    where : str
        Field of the study file, for messages.
    predict_every : int
        Predict and score at every n-th sample time.
    """

    estimator: EstimatorSpec
    param: str
    value: int | float | None
    where: str
    predict_every: int = 1

    @property
    def label(self) -> str:
        """The estimator's label in the results (a sweep's or a reference's)."""
        return self.estimator.label

    @property
    def key(self) -> VariantKey:
        """``(label, value)``: what identifies the variant in the results."""
        return (self.label, self.value)

    @property
    def value_text(self) -> str:
        """The value as a short label: ``10``, ``1e-08``, ``0.003``; "" for a reference."""
        return "" if self.value is None else short_number(self.value)


def _swept(
    sweep: EstimatorSweep, value: int | float, *, source: str, where: str, base_dir: Path | None
) -> EstimatorSpec:
    """The sweep's estimator with ``param = value``, validated (one-line error at ``where``).

    As :meth:`EstimatorSpec.with_params`, with the study file's folder as the
    place a ``module:Class`` plug-in may lie.
    """
    base = sweep.estimator
    data = {"kind": base.kind, "name": base.name, "params": {**base.params, sweep.param: value}}
    return validate_model(
        EstimatorSpec,
        data,
        source=f"{source}: {where}",
        what="estimator",
        context={"base_dir": base_dir},
    )


def study_variants(spec: StudySpec) -> list[EstimatorVariant]:
    """The references, then every sweep's values in order.

    Raises
    ------
    MrisimInputError
        A swept value that the estimator refuses, naming ``sweeps[i].values[j]``.
    """
    source = spec.source or "<study>"
    every = spec.predict_every
    out = [
        EstimatorVariant(r, "", None, f"references[{i}]", every)
        for i, r in enumerate(spec.references)
    ]
    for i, s in enumerate(spec.sweeps):
        s_every = every if s.predict_every is None else s.predict_every
        for j, v in enumerate(s.values):
            where = f"sweeps[{i}].values[{j}]"
            est = _swept(s, v, source=source, where=where, base_dir=spec.base_dir)
            out.append(EstimatorVariant(est, s.param, v, where, s_every))
    return out


# --------------------------------------------------------------------------- loading


def parse_study(data: Any, *, source: str = "<study>", base_dir: Path | None = None) -> StudySpec:
    """Validate a study mapping; build every variant's estimator once to check its keywords.

    Raises
    ------
    MrisimInputError
        One line naming ``source``, the field and what is allowed.
    """
    spec = validate_model(
        StudySpec,
        data,
        source=source,
        what="study",
        extra={"base_dir": base_dir, "source": source},
        context={"base_dir": base_dir, "source": source},
    )
    for variant in study_variants(spec):
        build_estimator(variant.estimator, where=f"{source}: {variant.where}", search_dir=base_dir)
    return spec


def load_study(path: str | Path) -> StudySpec:
    """Read and validate a study YAML file (one-line :class:`MrisimInputError` on failure)."""
    path = Path(path)
    data = load_yaml(path, what="study")
    return parse_study(data, source=str(path), base_dir=path.resolve().parent)
