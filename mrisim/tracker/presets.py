"""Tracker presets: ``trackers/NAME.yaml``, a tracker block by name.

A scenario (or study) writes ``tracker: {preset: NAME, ...overrides}``: the
preset's keys are taken first and the block's own keys replace them (a nested
key such as ``calibration_error`` is replaced as a whole). A preset file is::

    name: optical_marker            # default: the file's stem
    description: one line for `mrisim list`
    kind: in-bore optical marker camera
    tracker: {sigma_mm: 0.01, ...}  # tracker keys, as in a scenario
    sources:                        # every key of `tracker`, cited ...
      sigma_mm: "Author et al., Title, Journal year; URL"
    illustrative: [occlusion_rate_hz]   # ... or marked illustrative

Every key under ``tracker`` must appear under ``sources`` or under
``illustrative`` (not both). The tracker keys themselves are validated with
the scenario's :class:`~mrisim.tracker.spec.TrackerSpec` when a scenario names the preset.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from pydantic import Field, model_validator

from mrisim.config import Label, StrictModel, load_yaml, validate_model
from mrisim.errors import MrisimInputError

__all__ = [
    "TrackerPreset",
    "trackers_dir",
    "list_presets",
    "load_preset",
    "apply_preset",
]


class TrackerPreset(StrictModel):
    """A preset file: a tracker block with where each of its numbers comes from."""

    name: Label = Field(description="the preset's name (default: the file's stem)")
    description: str = Field(min_length=1, description="one line for `mrisim list`")
    kind: str = Field(min_length=1, description="the kind of tracking system")
    tracker: dict[str, Any] = Field(min_length=1, description="tracker keys, as in a scenario")
    sources: dict[str, str] = Field(default_factory=dict, description="key -> citation")
    illustrative: list[str] = Field(
        default_factory=list, description="keys whose values no source gives"
    )

    @model_validator(mode="after")
    def _every_key_accounted_for(self) -> TrackerPreset:
        if "preset" in self.tracker:
            raise ValueError("tracker: a preset cannot name another preset")
        cited, made_up = set(self.sources), set(self.illustrative)
        both = sorted(cited & made_up)
        if both:
            raise ValueError(f"{both[0]}: both cited (sources) and illustrative")
        bare = sorted(set(self.tracker) - cited - made_up)
        if bare:
            raise ValueError(
                f"tracker.{bare[0]}: cite its source under `sources` or list it under "
                "`illustrative`"
            )
        stray = sorted((cited | made_up) - set(self.tracker))
        if stray:
            raise ValueError(f"{stray[0]}: not a key of this preset's tracker block")
        return self


def trackers_dir() -> Path | None:
    """The directory of the shipped presets (repo-root ``trackers/``), or None if absent.

    Looked up next to the package (a source checkout or editable install), then
    under ``<sys.prefix>/share/mrisim/trackers`` (a data-files install).
    """
    candidates = [
        Path(__file__).resolve().parents[2] / "trackers",
        Path(sys.prefix) / "share" / "mrisim" / "trackers",
    ]
    return next((c for c in candidates if c.is_dir()), None)


def list_presets() -> list[str]:
    """Names of the shipped presets (file stems), sorted."""
    root = trackers_dir()
    return [] if root is None else sorted(p.stem for p in root.glob("*.yaml"))


def load_preset(name: str) -> TrackerPreset:
    """Read and validate the preset ``name``.

    Raises
    ------
    MrisimInputError
        An unknown name (the message lists the presets) or a malformed file.
    """
    root = trackers_dir()
    path = None if root is None else root / f"{name}.yaml"
    if path is None or "/" in name or name.startswith(".") or not path.is_file():
        available = ", ".join(list_presets()) or "none installed"
        raise MrisimInputError(f"unknown tracker preset {name!r}; available: {available}")
    data = load_yaml(path, what="tracker preset")
    if isinstance(data, dict):
        data = {"name": path.stem, **data}
    return validate_model(TrackerPreset, data, source=str(path), what="tracker preset")


def apply_preset(data: Any) -> Any:
    """A tracker mapping with its ``preset`` expanded: the preset's keys, then the block's.

    Anything that is not a mapping naming a preset is returned unchanged.

    Raises
    ------
    ValueError
        ``preset: ...`` for an unknown or malformed preset (pydantic turns it
        into the scenario's one-line error).
    """
    if not isinstance(data, dict) or data.get("preset") is None:
        return data
    name = data["preset"]
    if not isinstance(name, str):
        raise ValueError(f"preset: a preset name (one of {', '.join(list_presets())})")
    try:
        preset = load_preset(name)
    except MrisimInputError as exc:
        raise ValueError(f"preset: {exc}") from None
    return {**preset.tracker, **data}
