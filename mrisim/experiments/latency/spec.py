"""The latency study file: traces, trackers, latencies, estimators with their tuning grids."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Annotated, Any

from pydantic import BeforeValidator, Field, ValidationInfo, field_validator, model_validator

from mrisim.config import (
    GridValues,
    Int,
    Label,
    NonNegativeFloat,
    PositiveFloat,
    StrictModel,
    expand_values,
    load_yaml,
    require_unique,
    validate_model,
)
from mrisim.estimators import EstimatorSpec, build_estimator
from mrisim.experiments.deprecation import warn_deprecated
from mrisim.experiments.study.spec import StudyTrace
from mrisim.output import study_output_dir
from mrisim.tracker.model import TrackerConfig
from mrisim.tracker.presets import apply_preset
from mrisim.tracker.spec import TrackerSpec

#: Latencies in spokes: whole numbers, in the one grid syntax (a list, or {range: [...]}).
Spokes = Annotated[list[Int], BeforeValidator(expand_values)]

__all__ = ["LatencyTracker", "TunedEstimator", "ImagingSpec", "LatencySpec", "load_latency"]


class LatencyTracker(StrictModel):
    """One tracker: a name and its model, with its sample period ``tracker.period_ms``.

    The tracker's timing is spelled as in a scenario (``tracker.period_ms``,
    from the block or its preset); the study adds only the latencies it sweeps
    (``latencies_spokes``), so the block gives no ``latency_ms`` (a preset's is
    replaced by the study's) and no timing jitter. The old spelling, ``period_ms``
    beside ``tracker`` and ``latency_ms: 0`` inside it, is accepted for one
    release with a one-line deprecation message.
    """

    name: Label
    tracker: TrackerSpec = TrackerSpec()

    @model_validator(mode="before")
    @classmethod
    def _old_timing_spelling(cls, data: Any, info: ValidationInfo) -> Any:
        if not isinstance(data, dict):
            return data
        data = dict(data)
        source = (info.context or {}).get("source", "<latency study>")
        block = data.get("tracker")
        block = dict(block) if isinstance(block, dict) else ({} if block is None else block)
        if "period_ms" in data and isinstance(block, dict):
            period = data.pop("period_ms")
            warn_deprecated(
                source, f"trackers[{data.get('name')}].period_ms", "trackers[].tracker.period_ms"
            )
            if "period_ms" in block:
                raise ValueError("period_ms: give it once, in tracker.period_ms")
            if apply_preset(block).get("period_ms") is None:  # a preset's period won before
                block["period_ms"] = period
        if isinstance(block, dict) and "latency_ms" in block:
            if block["latency_ms"] != 0:
                raise ValueError(
                    "tracker.latency_ms: the study sets the latency (latencies_spokes); "
                    "leave it out"
                )
            block.pop("latency_ms")
            warn_deprecated(
                source, f"trackers[{data.get('name')}].tracker.latency_ms: 0", "leave it out"
            )
        if isinstance(block, dict):
            block["latency_ms"] = 0.0  # the study delays the samples itself
            data["tracker"] = block
        return data

    @field_validator("tracker")
    @classmethod
    def _untimed(cls, spec: TrackerSpec) -> TrackerSpec:
        if spec.period_ms is None:
            raise ValueError("period_ms: required (the tracker's sample period, ms)")
        if spec.sample_jitter_ms or spec.latency_jitter_ms:
            raise ValueError(
                "sample_jitter_ms and latency_jitter_ms must be 0 here: the study sets the "
                "latency (latencies_spokes)"
            )
        return spec

    @property
    def period_ms(self) -> float:
        """The sample period (ms)."""
        assert self.tracker.period_ms is not None
        return self.tracker.period_ms

    def config(self) -> TrackerConfig:
        """The tracker's model, delivering each sample at its time stamp (latency 0)."""
        return self.tracker.to_config(self.period_ms)


class TunedEstimator(StrictModel):
    """An estimator and the grid of its tunable parameters (every combination is tried)."""

    estimator: EstimatorSpec
    tune: dict[str, GridValues] = Field(default_factory=dict)
    predict_every: Int | None = Field(None, ge=1, description="score every n-th spoke")

    @model_validator(mode="before")
    @classmethod
    def _estimator_keys_beside(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return {"estimator": data}
        data = dict(data)
        if "estimator" not in data:
            spec = {k: data.pop(k) for k in ("kind", "name", "params") if k in data}
            data["estimator"] = spec
        return data

    @property
    def label(self) -> str:
        """The estimator's label."""
        return self.estimator.label

    def variants(self) -> list[dict[str, Any]]:
        """Every combination of the tuning grid as a parameter mapping (one empty if none)."""
        keys = list(self.tune)
        return [
            dict(zip(keys, combo, strict=True)) for combo in itertools.product(*self.tune.values())
        ]


class ImagingSpec(StrictModel):
    """The imaging part: a scenario run at a few latencies with the tuned estimators."""

    scenario: str = Field(description="base scenario file, relative to the study file")
    latencies_spokes: Spokes = Field(min_length=1)


class LatencySpec(StrictModel):
    """A validated latency study."""

    name: Label = "latency"
    seed: Int = Field(0, ge=0, lt=2**63)
    duration_s: PositiveFloat = Field(description="length of every trace (s)")
    spoke_ms: PositiveFloat = Field(description="the spoke time TR (ms)")
    latencies_spokes: Spokes = Field(min_length=1, description="latencies (spokes)")
    warmup_s: NonNegativeFloat = Field(3.0, description="not scored at the start (s)")
    trackers: list[LatencyTracker] = Field(min_length=1)
    recordings: list[StudyTrace] = Field(min_length=2, description="real recordings")
    synthetic: list[StudyTrace] = Field(default_factory=list, description="synthetic traces")
    tune_on: Label = Field(description="the recording every parameter is tuned on")
    # before `estimators`, whose validator checks that it names one of them
    reference: Label = Field("static", description="label the tuning score is relative to")
    estimators: list[TunedEstimator] = Field(min_length=1)
    predict_every: Int = Field(1, ge=1)
    imaging: ImagingSpec | None = None
    output: str | None = None
    base_dir: Path | None = Field(None, exclude=True)
    source: str | None = Field(None, exclude=True)

    @field_validator("latencies_spokes")
    @classmethod
    def _positive_sorted(cls, values: list[int]) -> list[int]:
        if any(v < 1 for v in values) or sorted(set(values)) != values:
            raise ValueError("must be increasing whole numbers of spokes, at least 1")
        return values

    @field_validator("tune_on")
    @classmethod
    def _a_recording(cls, name: str, info: ValidationInfo) -> str:
        names = [r.name for r in info.data.get("recordings", [])]
        if name not in names:
            raise ValueError(f"{name!r} is not a recording; allowed: {', '.join(names)}")
        return name

    @field_validator("estimators")
    @classmethod
    def _unique(
        cls, estimators: list[TunedEstimator], info: ValidationInfo
    ) -> list[TunedEstimator]:
        labels = [e.label for e in estimators]
        require_unique(labels, "estimator labels")
        ref = info.data.get("reference")
        if ref is not None and ref not in labels:
            raise ValueError(
                f"the reference {ref!r} is not among the estimators; allowed: {', '.join(labels)}"
            )
        return estimators

    @model_validator(mode="after")
    def _unique_traces(self) -> LatencySpec:
        require_unique([t.name for t in [*self.recordings, *self.synthetic]], "trace names")
        longest_s = self.latencies_spokes[-1] * self.spoke_s
        if self.warmup_s <= longest_s:
            raise ValueError(
                f"warmup_s ({self.warmup_s:g} s) must exceed the largest latency ({longest_s:g} s)"
            )
        return self

    @property
    def spoke_s(self) -> float:
        """The spoke time (s)."""
        return self.spoke_ms / 1e3

    def output_dir(self) -> Path:
        """``output`` relative to the study file, else mrisim-runs/NAME."""
        return study_output_dir(self.name, self.output, self.base_dir)


def with_params(est: EstimatorSpec, params: dict[str, Any], *, where: str, base_dir: Path | None):
    """``est`` with ``params`` set on top of its own, validated (one line on failure)."""
    data = {"kind": est.kind, "name": est.name, "params": {**est.params, **params}}
    return validate_model(
        EstimatorSpec, data, source=where, what="estimator", context={"base_dir": base_dir}
    )


def load_latency(path: str | Path) -> LatencySpec:
    """Read and validate a latency study; build every grid point's estimator once."""
    path = Path(path)
    base_dir = path.resolve().parent
    data = load_yaml(path, what="latency study")
    spec = validate_model(
        LatencySpec,
        data,
        source=str(path),
        what="latency study",
        extra={"base_dir": base_dir, "source": str(path)},
        context={"base_dir": base_dir, "source": str(path)},
    )
    for i, est in enumerate(spec.estimators):
        for params in est.variants():
            where = f"{path}: estimators[{i}].tune"
            built = with_params(est.estimator, params, where=where, base_dir=base_dir)
            build_estimator(built, where=where, search_dir=base_dir)
    return spec
