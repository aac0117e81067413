"""A sweep file: its model, its grid points and each point's scenario.

The file's keys are described in :mod:`mrisim.experiments.sweep`; the run
(the table, resuming, the runner) is :mod:`mrisim.experiments.sweep.run`.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from itertools import product
from pathlib import Path
from typing import Any

from pydantic import Field

from mrisim import __version__
from mrisim.config import GridValues, Label, StrictModel, load_yaml, validate_model
from mrisim.errors import MrisimInputError
from mrisim.estimators.registry import label_of
from mrisim.output import run_output_dir
from mrisim.scenario import Scenario, parse_scenario

__all__ = [
    "MAX_POINTS",
    "SweepSpec",
    "load_sweep",
    "grid_points",
    "apply_override",
    "point_hash",
    "point_scenario",
]


class SweepSpec(StrictModel):
    """A validated sweep file."""

    name: Label = Field("sweep")
    scenario: str = Field(description="base scenario YAML, relative to the sweep file")
    output: str | None = Field(None, description="CSV table; default mrisim-runs/NAME/sweep.csv")
    grid: dict[str, GridValues] = Field(min_length=1, description="dotted key -> values")
    base_dir: Path | None = Field(None, exclude=True)

    def output_path(self) -> Path:
        """Where the table goes."""
        if self.output is None:
            return run_output_dir(self.name) / "sweep.csv"
        return (self.base_dir or Path.cwd()) / self.output


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (one-line :class:`MrisimInputError` on failure)."""
    path = Path(path)
    data = load_yaml(path, what="sweep")
    return validate_model(
        SweepSpec, data, source=str(path), what="sweep", extra={"base_dir": path.resolve().parent}
    )


#: The most points a sweep may have: each is a validated scenario held in memory.
MAX_POINTS = 100_000


def grid_points(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid, in a fixed order (the last key fastest).

    A value repeated under one key is one value (its first place counts):
    ``seed: [1, 1, 2]`` is two points, not three, so a table holds each point
    once.

    Raises
    ------
    MrisimInputError
        More than :data:`MAX_POINTS` points (counted before any is made).
    """
    keys = list(grid)
    values = [_distinct(grid[k]) for k in keys]
    n_points = math.prod(len(v) for v in values)
    if n_points > MAX_POINTS:
        sizes = " x ".join(f"{len(v)} {k}" for k, v in zip(keys, values, strict=True))
        raise MrisimInputError(
            f"sweep grid: {n_points} points ({sizes}); at most {MAX_POINTS} in one sweep"
        )
    return [dict(zip(keys, combo, strict=True)) for combo in product(*values)]


def _distinct(values: list[Any]) -> list[Any]:
    """``values`` without repeats, by their JSON text (so 1 and 1.0 stay two values)."""
    seen: dict[str, Any] = {}
    for v in values:
        seen.setdefault(json.dumps(v, sort_keys=True, default=str), v)
    return list(seen.values())


def apply_override(data: dict[str, Any], key: str, value: Any) -> None:
    """Set a dotted ``key`` in a scenario mapping, in place.

    ``estimators.LABEL`` selects the estimator whose ``name`` (or kind) is
    LABEL; a bare-string estimator entry is expanded to a mapping first.

    Raises
    ------
    KeyError
        If an intermediate key does not exist (the message says which).
    """
    parts = key.split(".")
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            node = _estimator_entry(node, part, ".".join(parts[: depth + 1]))
        else:
            if part not in node:
                node[part] = {}
            node = node[part]
    last = parts[-1]
    if isinstance(node, list):
        raise KeyError(f"{key}: cannot replace a whole list entry")
    node[last] = value


def _estimator_entry(entries: list[Any], label: str, where: str) -> dict[str, Any]:
    for i, entry in enumerate(entries):
        spec = {"kind": entry} if isinstance(entry, str) else entry
        if label_of(str(spec.get("kind", spec.get("estimator", ""))), spec.get("name")) == label:
            entries[i] = spec
            spec.setdefault("params", {})
            return spec
    raise KeyError(f"{where}: no estimator labelled {label!r}")


def point_scenario(spec: SweepSpec, base: dict[str, Any], point: dict[str, Any]) -> Scenario:
    """The scenario of one grid point: ``base`` with the point's overrides, validated."""
    source = f"{spec.base_dir / spec.scenario if spec.base_dir else spec.scenario}"
    data = copy.deepcopy(base)
    for key, value in point.items():
        try:
            apply_override(data, key, value)
        except KeyError as exc:
            raise MrisimInputError(f"sweep grid: {exc.args[0]}") from None
    where = f"{source} with " + ", ".join(f"{k}={v}" for k, v in point.items())
    return parse_scenario(data, source=where, base_dir=Path(source).resolve().parent)


def point_hash(scenario: Scenario) -> str:
    """16 hex digits identifying a fully resolved point: what its results depend on.

    The resolved scenario (every default filled in), the bytes of every file it
    reads (phantom, traces) and the mrisim version.
    """
    files = {
        name: hashlib.sha256(Path(path).read_bytes()).hexdigest()
        for name, path in scenario.input_files().items()
    }
    text = json.dumps(
        {"mrisim": __version__, "scenario": scenario.model_dump(mode="json"), "files": files},
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]
