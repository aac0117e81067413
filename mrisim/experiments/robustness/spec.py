"""The robustness study file: a base scenario, realism factors, presets, seeds, targets.

A robustness study runs one base scenario (imaging included, so NRMSE as well
as pose errors) many times: for every value of every *factor* (one
scenario key, the others at the base's values) and for every *tracker
preset*, each over the same seeds. The file::

    name: robustness
    scenario: base.yaml             # relative to this file
    seeds: 10                       # seeds 0..9, or a list, or {range: [...]}
    output: ../../results/robustness
    factors:
      - name: dropouts
        label: missing entries (fraction)
        key: tracker.dropout_probability
        values: [0.0, 0.02, 0.05, 0.1]
      - name: outliers
        key: tracker.outlier_probability
        values: [0.0, 0.01, 0.02]
        estimators: [...]           # added to the base's, for this factor only
    presets: [paper_em, optical_marker, markerless_surface]
    targets:
      - {name: dropout, factor: dropouts, value: 0.05, ratio: 1.5, estimators: [...]}
    recovery: {burst_s: 0.5}        # the occlusion-recovery check (tracking only)

A factor's first value should be the base scenario's own value (the clean
run), against which targets are judged; points that give the same scenario
(the clean run of every factor) are run once. A value that is a list (such
as ``calibration_error.rot_deg``) is plotted against its Euclidean norm.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator, model_validator

from mrisim.config import (
    GridValues,
    Label,
    PositiveFloat,
    StrictModel,
    load_yaml,
    require_unique,
    validate_model,
)
from mrisim.errors import MrisimInputError
from mrisim.estimators.spec import EstimatorSpec
from mrisim.experiments.sweep.spec import apply_override
from mrisim.output import study_output_dir
from mrisim.scenario import Scenario, parse_scenario
from mrisim.tracker.presets import list_presets

__all__ = [
    "Point",
    "study_points",
    "estimator_labels",
    "Factor",
    "Target",
    "RecoverySpec",
    "RobustnessSpec",
    "load_robustness",
    "factor_x",
]


def factor_x(value: Any) -> float:
    """A factor value as a number for the plots: itself, or a list's Euclidean norm."""
    if isinstance(value, list | tuple):
        return float(math.sqrt(sum(float(v) ** 2 for v in value)))
    return float(value)


class Factor(StrictModel):
    """One realism factor: a scenario key and the values it takes."""

    name: Label = Field(description="label in the results and file names")
    label: str | None = Field(None, description="axis label of the plot; default the key")
    key: str = Field(min_length=1, description="dotted scenario key, as in a sweep")
    values: GridValues = Field(description="the values, the clean one first")
    estimators: list[EstimatorSpec] = Field(
        default_factory=list, description="estimators added to the base's for this factor"
    )

    @field_validator("values")
    @classmethod
    def _plottable(cls, values: list[Any]) -> list[Any]:
        for j, v in enumerate(values):
            try:
                x = factor_x(v)
            except (TypeError, ValueError):
                raise ValueError(f"[{j}]: {v!r} is not a number or a list of numbers") from None
            if not math.isfinite(x):
                raise ValueError(f"[{j}]: {v!r} is not finite")
        return values

    @property
    def axis_label(self) -> str:
        """The plot's x label."""
        return self.label or self.key


class Target(StrictModel):
    """A robustness target: estimators' errors at one factor value over their clean errors."""

    name: Label
    factor: Label = Field(description="the factor (its first value is the clean run)")
    value: Any = Field(description="the factor value the target is judged at")
    ratio: PositiveFloat = Field(description="largest allowed ratio of mean errors")
    estimators: list[Label] = Field(min_length=1, description="estimator labels judged")


class RecoverySpec(StrictModel):
    """The occlusion-recovery check: a still, turned head loses the tracker for a while.

    Tracking only (no imaging): a still head loses the tracker for
    ``burst_s`` (every sample missing), turns by ``hold_deg`` about z (and
    shifts by 1 mm along x) during the burst's middle half, as a head that
    turned out of the camera's view, and is still again when the tracker sees
    it; the estimators must then catch up with the new pose. An estimator's
    error on a still head is noise that wanders, so
    its still-head level is a range, not a value: the 95th percentile of its
    rotation error, averaged over ``smooth_ms``, over the 0.3 s before the
    burst. The recovery time is the time from the burst's end until the
    averaged error stays within ``factor`` times that level plus
    ``slack_deg``.
    """

    hold_deg: PositiveFloat = 3.0
    burst_start_s: PositiveFloat = 0.6
    burst_s: PositiveFloat = 0.5
    duration_s: PositiveFloat = 2.0
    smooth_ms: PositiveFloat = 50.0
    factor: PositiveFloat = 1.5
    slack_deg: PositiveFloat = 0.02

    @model_validator(mode="after")
    def _fits(self) -> RecoverySpec:
        if self.burst_start_s < 0.4 or self.burst_start_s + self.burst_s > self.duration_s - 0.3:
            raise ValueError(
                "the burst must start after 0.4 s and end at least 0.3 s before duration_s"
            )
        return self


class RobustnessSpec(StrictModel):
    """A validated robustness study file."""

    name: Label = Field("robustness", description="label; default output mrisim-runs/NAME")
    scenario: str = Field(description="base scenario YAML, relative to this file")
    seeds: int | GridValues = Field(10, description="a count (seeds 0..n-1) or a list of seeds")
    output: str | None = Field(None, description="output folder, relative to this file")
    factors: list[Factor] = Field(min_length=1)
    presets: list[str] = Field(default_factory=list, description="tracker presets to rank on")
    targets: list[Target] = Field(default_factory=list)
    recovery: RecoverySpec | None = Field(None, description="the occlusion-recovery check")
    base_dir: Path | None = Field(None, exclude=True)
    source: str | None = Field(None, exclude=True)

    @field_validator("seeds")
    @classmethod
    def _seed_list(cls, seeds: int | list[Any]) -> int | list[Any]:
        values = list(range(seeds)) if isinstance(seeds, int) else seeds
        if isinstance(seeds, int) and seeds < 1:
            raise ValueError("at least one seed")
        if any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in values):
            raise ValueError("seeds are integers >= 0")
        if len(set(values)) != len(values):
            raise ValueError("seeds must be unique")
        return seeds

    @field_validator("factors")
    @classmethod
    def _unique_factors(cls, factors: list[Factor]) -> list[Factor]:
        require_unique([f.name for f in factors], "factor names")
        return factors

    @field_validator("presets")
    @classmethod
    def _known_presets(cls, presets: list[str]) -> list[str]:
        known = list_presets()
        for j, name in enumerate(presets):
            if name not in known:
                raise ValueError(f"[{j}]: unknown tracker preset {name!r}; available: {known}")
        return presets

    @model_validator(mode="after")
    def _targets_name_factors(self) -> RobustnessSpec:
        factors = {f.name: f for f in self.factors}
        for j, t in enumerate(self.targets):
            if t.factor not in factors:
                raise ValueError(f"targets[{j}].factor: {t.factor!r} is not a factor")
            if t.value not in factors[t.factor].values:
                raise ValueError(f"targets[{j}].value: {t.value!r} is not a value of {t.factor}")
        return self

    @property
    def seed_list(self) -> list[int]:
        """The seeds, in order."""
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)

    def output_dir(self) -> Path:
        """Where the results go: ``output`` relative to the file, else mrisim-runs/NAME."""
        return study_output_dir(self.name, self.output, self.base_dir)

    def scenario_path(self) -> Path:
        """The base scenario file."""
        return (self.base_dir or Path.cwd()) / self.scenario

    def factor(self, name: str) -> Factor:
        """The factor with this name."""
        return next(f for f in self.factors if f.name == name)


def load_robustness(path: str | Path) -> RobustnessSpec:
    """Read and validate a robustness study file (one-line :class:`MrisimInputError`).

    The base scenario is checked to exist here; its content is validated with
    every point when the study runs (before any is simulated).
    """
    path = Path(path)
    data = load_yaml(path, what="robustness study")
    spec = validate_model(
        RobustnessSpec,
        data,
        source=str(path),
        what="robustness study",
        extra={"base_dir": path.resolve().parent, "source": str(path)},
    )
    if not spec.scenario_path().is_file():
        raise MrisimInputError(f"{path}: scenario: {spec.scenario_path()} not found")
    return spec


# --------------------------------------------------------------------------- points


@dataclass(frozen=True)
class Point:
    """One run of the study and where its result is reported.

    Attributes
    ----------
    group : str
        A factor's name, or ``"preset"``.
    key : str
        The factor's scenario key, or the preset's name.
    value : object
        The factor's value (None for a preset).
    seed : int
        The scenario's seed.
    data : dict
        The scenario mapping that is run.
    run_key : str
        What identifies the run: the resolved scenario (every default filled
        in), so that equal scenarios, however written, are run once.
    """

    group: str
    key: str
    value: Any
    seed: int
    data: dict[str, Any]
    run_key: str = ""


def _estimator_entries(base: dict[str, Any], extra: list) -> list[Any]:
    return list(base.get("estimators", [])) + [e.model_dump(mode="json") for e in extra]


def study_points(spec: RobustnessSpec) -> tuple[list[Point], dict[str, Scenario]]:
    """Every point of the study and every distinct scenario, validated.

    Raises
    ------
    MrisimInputError
        A point whose scenario is invalid, naming the factor, value and seed.
    """
    source = spec.source or "<robustness>"
    base = load_yaml(spec.scenario_path(), what="scenario")
    if not isinstance(base, dict):
        raise MrisimInputError(f"{spec.scenario_path()}: a scenario must be a YAML mapping")
    points: list[Point] = []
    for factor in spec.factors:
        for value in factor.values:
            for seed in spec.seed_list:
                data = copy.deepcopy(base)
                try:
                    apply_override(data, factor.key, copy.deepcopy(value))
                except KeyError as exc:
                    raise MrisimInputError(f"{source}: factors: {exc.args[0]}") from None
                data["seed"] = seed
                data["estimators"] = _estimator_entries(base, factor.estimators)
                points.append(Point(factor.name, factor.key, value, seed, data))
    for name in spec.presets:
        for seed in spec.seed_list:
            data = copy.deepcopy(base)
            data["tracker"] = {"preset": name}
            data["seed"] = seed
            points.append(Point("preset", name, None, seed, data))
    scenarios: dict[str, Scenario] = {}
    keyed = []
    for p in points:
        where = f"{source} ({p.group} {p.key}={p.value}, seed {p.seed})"
        scenario = parse_scenario(p.data, source=where, base_dir=spec.scenario_path().parent)
        run_key = json.dumps(scenario.model_dump(mode="json"), sort_keys=True)
        scenarios.setdefault(run_key, scenario)
        keyed.append(replace(p, run_key=run_key))
    return keyed, scenarios


def estimator_labels(base: dict[str, Any], *, source: str, base_dir: Path) -> list[str]:
    """The labels of the base scenario's estimators (validated, defaults filled in)."""
    return [e.label for e in parse_scenario(base, source=source, base_dir=base_dir).estimators]
