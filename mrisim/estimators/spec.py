"""One estimator of a run, as every file names it: a kind, a label and parameters.

:class:`EstimatorSpec` is used by scenarios (``estimators:``), sweeps
(``estimators.LABEL.params.KEY``) and studies (``references:`` and
``sweeps:``). A bare string is shorthand for ``{kind: STRING}``. The
parameters are validated when the spec is, with the estimator's own model
where it has one, and replaced by the resolved set with every default filled
in, so that the resolved scenario records them.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import AliasChoices, Field, ValidationInfo, field_validator, model_validator

from mrisim.config import Label, StrictModel, validate_model
from mrisim.estimators.registry import (
    estimator_class,
    instantiate,
    label_of,
    params_model,
    resolve_params,
)

if TYPE_CHECKING:
    from mrisim.estimators.contract import Estimator
    from mrisim.geometry.pose import RigidMotion

__all__ = ["EstimatorSpec", "build_estimator", "spec_search_dir"]


def spec_search_dir(info: ValidationInfo) -> Path | None:
    """The folder a ``module:Class`` plug-in may lie in: the file's, from the validation context."""
    context = info.context or {}
    base = context.get("base_dir")
    return None if base is None else Path(base)


class EstimatorSpec(StrictModel):
    """An estimator: its kind, its label in the results and its parameters.

    Attributes
    ----------
    kind : str
        A built-in or entry-point name, or ``package.module:Class``
        (``estimator:`` is accepted as another spelling, as study files use).
    name : str, optional
        Label in the results; default the kind (for ``module:Class``, the
        class's ``name`` attribute, else the class name).
    params : dict
        Constructor keywords; after validation, every parameter with its
        default filled in.
    """

    kind: str = Field(
        min_length=1,
        validation_alias=AliasChoices("kind", "estimator"),
        description="registered name or 'package.module:Class'",
    )
    name: Label | None = Field(
        None, description="label in the results (letters, digits, _ . + -); default the kind"
    )
    params: dict[str, Any] = Field(
        default_factory=dict, validate_default=True, description="constructor keywords"
    )

    @model_validator(mode="before")
    @classmethod
    def _from_string(cls, data: Any) -> Any:
        return {"kind": data} if isinstance(data, str) else data

    @field_validator("kind")
    @classmethod
    def _known(cls, kind: str, info: ValidationInfo) -> str:
        # Resolving the parameter model checks built-ins without importing them
        # and imports (and checks) any other estimator class.
        if params_model(kind, where=None, search_dir=spec_search_dir(info)) is None:
            estimator_class(kind, where=None, search_dir=spec_search_dir(info))
        return kind

    @field_validator("params")
    @classmethod
    def _resolved(cls, params: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
        kind = info.data.get("kind")
        if kind is None:  # the kind failed already; that error is the one to report
            return params
        return resolve_params(kind, params, where=None, search_dir=spec_search_dir(info))

    @property
    def label(self) -> str:
        """The name used in results (:func:`~mrisim.estimators.registry.label_of`)."""
        return label_of(self.kind, self.name)

    def with_params(self, **changes: Any) -> EstimatorSpec:
        """A validated copy with some parameters changed."""
        return EstimatorSpec.model_validate(
            {"kind": self.kind, "name": self.name, "params": {**self.params, **changes}}
        )


def build_estimator(
    spec: EstimatorSpec | str | Mapping[str, Any],
    params: Mapping[str, Any] | None = None,
    /,
    *,
    truth: RigidMotion | None = None,
    where: str = "estimator",
    search_dir: Path | None = None,
) -> Estimator:
    """Construct the estimator a spec describes.

    Parameters
    ----------
    spec : EstimatorSpec, str or mapping
        A validated spec, a kind (``"hankel"``) or a mapping validated into
        one (``{"kind": "hankel", "params": {"window": 10}}``).
    params : mapping, optional
        With a kind: its parameters (``build_estimator("hankel", {"window": 10})``).
    truth : RigidMotion, optional
        Ground truth, for the estimators that need it (the oracle).
    where : str
        Location for error messages.
    search_dir : Path, optional
        Folder searched first for a ``module:Class`` module.

    Raises
    ------
    MrisimInputError
        An unknown kind, bad parameters, or a constructor that rejects them.
    """
    if params is not None and not isinstance(spec, str):
        raise TypeError("params go with a kind; a spec or mapping carries its own")
    if not isinstance(spec, EstimatorSpec):
        data = {"kind": spec, "params": dict(params or {})} if isinstance(spec, str) else dict(spec)
        spec = validate_model(
            EstimatorSpec, data, source=where, what="estimator", context={"base_dir": search_dir}
        )
    return instantiate(spec.kind, spec.params, truth=truth, where=where, search_dir=search_dir)
