"""Estimators by name: the built-in table, entry points and ``module:Class`` references.

Every estimator is reached by one route, :func:`estimator_class`:

- a built-in name, looked up in :data:`BUILTINS`, a table of ``module:Class``
  references (nothing is imported until an estimator is asked for, so naming
  the estimators costs nothing);
- a name in the ``mrisim.estimators`` entry-point group (a third-party
  package);
- a ``package.module:Class`` reference. Naming a module imports it, as with
  any Python plug-in; the module may lie beside the scenario file. What it
  names must be a class with ``reset``, ``update`` and ``predict``: nothing
  else is called.

Parameters are resolved by :func:`resolve_params`: an estimator's ``Params``
model (:class:`~mrisim.estimators.params.EstimatorParams`) validates them and
fills in every default; a class without one takes plain keywords, checked
against its signature. The built-ins' parameter models live in light modules
of their own, so that validating a scenario does not import numba or filterpy.
"""

from __future__ import annotations

import importlib
import inspect
import json
import re
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import ValidationError

from mrisim.config import LABEL_PATTERN, format_validation_error
from mrisim.errors import MrisimInputError
from mrisim.estimators.contract import CONTRACT_METHODS
from mrisim.estimators.params import EstimatorParams

if TYPE_CHECKING:
    from mrisim.estimators.contract import Estimator
    from mrisim.geometry.pose import RigidMotion

__all__ = [
    "ENTRY_POINT_GROUP",
    "BuiltinEstimator",
    "BUILTINS",
    "registered_names",
    "estimator_class",
    "params_model",
    "resolve_params",
    "instantiate",
    "label_of",
]

ENTRY_POINT_GROUP = "mrisim.estimators"


@dataclass(frozen=True)
class BuiltinEstimator:
    """One row of the built-in table.

    Attributes
    ----------
    estimator : str
        ``module:Class`` of the estimator.
    params : str
        ``module:Model`` of its parameters (a light module).
    summary : str
        One line for ``mrisim list``.
    """

    estimator: str
    params: str
    summary: str


BUILTINS: dict[str, BuiltinEstimator] = {
    "oracle": BuiltinEstimator(
        "mrisim.estimators.reference:OracleEstimator",
        "mrisim.estimators.reference:NoParams",
        "the true pose at the spoke's time: its acquisition is the gold standard",
    ),
    "none": BuiltinEstimator(
        "mrisim.estimators.reference:NoCorrection",
        "mrisim.estimators.reference:NoParams",
        "no correction: the FOV stays at the reference pose",
    ),
    "static": BuiltinEstimator(
        "mrisim.estimators.static:StaticEstimator",
        "mrisim.estimators.static:StaticParams",
        "least-squares pose of the newest sample, projected to SO(3) (the paper's static fit)",
    ),
    "ukf": BuiltinEstimator(
        "mrisim.estimators.filters.ukf:UkfEstimator",
        "mrisim.estimators.filters.params:UkfParams",
        "unscented Kalman filter with random-walk dynamics (the paper's comparison)",
    ),
    "kalman_cv": BuiltinEstimator(
        "mrisim.estimators.filters.kalman_cv:KalmanCvEstimator",
        "mrisim.estimators.filters.params:KalmanCvParams",
        "constant-velocity Kalman filter on the static fits",
    ),
    "hankel": BuiltinEstimator(
        "mrisim.estimators.hankel.estimator:HankelEstimator",
        "mrisim.estimators.hankel.params:HankelParams",
        "nuclear-norm Hankel inpainting over a sliding window (the paper's method)",
    ),
    "imm": BuiltinEstimator(
        "mrisim.estimators.filters.imm:ImmEstimator",
        "mrisim.estimators.filters.params:ImmParams",
        "interacting multiple models (still head, constant velocity) on the rigid fits",
    ),
    "adaptive": BuiltinEstimator(
        "mrisim.estimators.filters.adaptive:AdaptiveCvEstimator",
        "mrisim.estimators.filters.params:AdaptiveCvParams",
        "constant-velocity Kalman filter that estimates its process noise from its innovations",
    ),
    "hankel_kalman": BuiltinEstimator(
        "mrisim.estimators.hankel.identified:HankelKalmanEstimator",
        "mrisim.estimators.hankel.identified_params:HankelKalmanParams",
        "the Hankel window's model realised (Ho-Kalman) and driving a Kalman predictor",
    ),
    "ensemble": BuiltinEstimator(
        "mrisim.estimators.ensemble:EnsembleEstimator",
        "mrisim.estimators.ensemble:EnsembleParams",
        "online mixing of estimators (fixed share or Hedge) with a regret bound",
    ),
}


def _at(where: str | None, message: str) -> str:
    """``where: message``, or the message alone inside a model's validator (``where=None``)."""
    return message if where is None else f"{where}: {message}"


def _entry_points() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def registered_names() -> list[str]:
    """Names of the built-in and entry-point estimators, sorted (nothing is imported)."""
    return sorted(set(BUILTINS) | set(_entry_points()))


def label_of(kind: str, name: str | None = None, *, search_dir: Path | None = None) -> str:
    """The label of an estimator in results.

    ``name`` when given; else the kind for a built-in or entry-point name; for
    a ``module:Class`` plug-in, the class's ``name`` attribute when it is a
    valid label (``hold_last``), else the class name (``HoldLast``).
    """
    if name:
        return name
    if ":" not in kind:
        return kind
    class_name = kind.rsplit(":", 1)[-1]
    try:
        cls = estimator_class(kind, where=None, search_dir=search_dir)
    except MrisimInputError:  # reported where the kind is checked; the label is only a name
        return class_name
    own = getattr(cls, "name", None)
    return own if isinstance(own, str) and re.fullmatch(LABEL_PATTERN, own) else class_name


@contextmanager
def _importable_from(search_dir: Path | None) -> Iterator[None]:
    """``search_dir`` first on ``sys.path`` for the duration (a plug-in beside the scenario)."""
    if search_dir is None:
        yield
        return
    entry = str(Path(search_dir).resolve())
    sys.path.insert(0, entry)
    try:
        yield
    finally:
        try:
            sys.path.remove(entry)
        except ValueError:
            pass


def _import_reference(ref: str, *, where: str | None, search_dir: Path | None = None) -> Any:
    """The attribute a ``module:attr`` reference names."""
    module_name, _, attr = ref.partition(":")
    if not module_name or not attr:
        raise MrisimInputError(_at(where, f"{ref!r} is not a 'package.module:Class' reference"))
    try:
        with _importable_from(search_dir):
            module = importlib.import_module(module_name)
    except ImportError as exc:
        raise MrisimInputError(_at(where, f"cannot import estimator {ref!r} ({exc})")) from None
    except SyntaxError as exc:  # the module's own text: one line naming its file and line
        place = f"{Path(exc.filename or module_name).name} line {exc.lineno}"
        raise MrisimInputError(
            _at(where, f"cannot import estimator {ref!r}: syntax error in {place} ({exc.msg})")
        ) from None
    except Exception as exc:  # noqa: BLE001 - the module raised while importing: a bad input
        message = str(exc).splitlines()[0] if str(exc) else ""
        raise MrisimInputError(
            _at(
                where,
                f"cannot import estimator {ref!r}: importing it raised "
                f"{type(exc).__name__}{': ' + message if message else ''}",
            )
        ) from None
    try:
        return getattr(module, attr)
    except AttributeError:
        raise MrisimInputError(
            _at(where, f"cannot import estimator {ref!r} (module {module_name!r} has no {attr!r})")
        ) from None


def _check_class(obj: Any, kind: str, where: str | None) -> type:
    """``obj`` if it is a class with the contract's methods; refused before anything is called."""
    if not inspect.isclass(obj):
        raise MrisimInputError(
            _at(
                where,
                f"{kind!r} is not an estimator class (it is a {type(obj).__name__}); "
                "allowed: a class with reset, update and predict",
            )
        )
    missing = [m for m in CONTRACT_METHODS if not callable(getattr(obj, m, None))]
    if missing:
        raise MrisimInputError(
            _at(
                where,
                f"{kind!r} is not an estimator class: it has no {', '.join(missing)} "
                "method; allowed: a class with reset, update and predict",
            )
        )
    return obj


def _plugin_class(obj: Any, kind: str, where: str | None) -> type:
    """A plug-in's class, checked; ``needs_truth`` is reserved to the built-in oracle."""
    if not kind.isascii():
        raise MrisimInputError(
            _at(
                where,
                f"{kind!r} is not ASCII; results.h5 and the exports store estimator kinds and "
                "labels as ASCII: import the class under an ASCII module and class name",
            )
        )
    cls = _check_class(obj, kind, where)
    if getattr(cls, "needs_truth", False):
        raise MrisimInputError(
            _at(
                where,
                f"{kind!r} sets needs_truth = True, which only the built-in oracle may: a "
                "plug-in estimates the pose from the tracker samples, never from the ground truth",
            )
        )
    return cls


def estimator_class(
    kind: str, *, where: str | None = "estimator", search_dir: Path | None = None
) -> type:
    """The estimator class for a built-in name, an entry point or a ``module:Class``.

    Parameters
    ----------
    kind : str
        The estimator's kind.
    where : str
        Location for error messages (file and field).
    search_dir : Path, optional
        Folder searched first for a ``module:Class`` module (the scenario's).

    Raises
    ------
    MrisimInputError
        If the name is unknown, the reference cannot be imported, or it does
        not name an estimator class.
    """
    if kind in BUILTINS:
        return _check_class(_import_reference(BUILTINS[kind].estimator, where=where), kind, where)
    eps = _entry_points()
    if kind in eps:
        try:
            obj = eps[kind].load()
        except Exception as exc:  # a broken third-party package: one line, not a traceback
            raise MrisimInputError(_at(where, f"cannot load estimator {kind!r} ({exc})")) from None
        return _plugin_class(obj, kind, where)
    if ":" in kind:
        obj = _import_reference(kind, where=where, search_dir=search_dir)
        return _plugin_class(obj, kind, where)
    allowed = ", ".join(registered_names())
    raise MrisimInputError(
        _at(where, f"unknown estimator {kind!r}; allowed: {allowed}, or 'package.module:Class'")
    )


def params_model(
    kind: str, *, where: str | None = "estimator", search_dir: Path | None = None
) -> type[EstimatorParams] | None:
    """The parameter model of an estimator kind, or None for plain keywords.

    For a built-in only the light parameter module is imported.
    """
    if kind in BUILTINS:
        return _import_reference(BUILTINS[kind].params, where=where)
    model = getattr(estimator_class(kind, where=where, search_dir=search_dir), "Params", None)
    if isinstance(model, type) and issubclass(model, EstimatorParams):
        return model
    return None


def _json_value(value: Any) -> bool:
    try:
        json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        return False
    return True


def resolve_params(
    kind: str,
    params: Mapping[str, Any],
    *,
    where: str | None = "estimator",
    search_dir: Path | None = None,
) -> dict[str, Any]:
    """Validate an estimator's parameters and fill in every default.

    Returns
    -------
    dict
        JSON-compatible keywords for the constructor: the model's dump for a
        typed estimator; for plain keywords, the given ones plus the
        signature's JSON-compatible defaults.

    Raises
    ------
    pydantic.ValidationError
        A typed parameter is bad (the error names the field).
    ValueError
        A plain keyword is not in the signature.
    MrisimInputError
        The kind itself cannot be resolved.
    """
    model = params_model(kind, where=where, search_dir=search_dir)
    if model is not None:
        return model.model_validate(dict(params)).model_dump(mode="json")
    cls = estimator_class(kind, where=where, search_dir=search_dir)
    signature = inspect.signature(cls)
    free = [
        p
        for p in signature.parameters.values()
        if p.name != "truth" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    ]
    takes_any = any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values())
    known = {p.name for p in free}
    unknown = sorted(set(params) - known)
    if unknown and not takes_any:
        allowed = ", ".join(sorted(known)) or "none"
        raise ValueError(f"unknown parameter {unknown[0]!r} of {kind!r}; allowed: {allowed}")
    out = dict(params)
    for p in free:
        if p.name not in out and p.default is not p.empty and _json_value(p.default):
            out[p.name] = p.default
    return out


def instantiate(
    kind: str,
    params: Mapping[str, Any],
    *,
    truth: RigidMotion | None = None,
    where: str | None = "estimator",
    search_dir: Path | None = None,
) -> Estimator:
    """Construct an estimator from already resolved parameters.

    Parameters
    ----------
    kind : str
        The estimator's kind.
    params : mapping
        Keywords for its constructor (:func:`resolve_params` output).
    truth : RigidMotion, optional
        Ground truth, passed as ``truth=`` only to classes with
        ``needs_truth = True``.
    where : str
        Location for error messages.
    search_dir : Path, optional
        Folder searched first for a ``module:Class`` module.

    Raises
    ------
    MrisimInputError
        Unknown kind, missing truth, or a constructor that rejects its
        parameters (a ValueError or TypeError from it).
    """
    cls = estimator_class(kind, where=where, search_dir=search_dir)
    kwargs = dict(params)
    if getattr(cls, "needs_truth", False):
        if truth is None:
            raise MrisimInputError(_at(where, f"estimator {kind!r} needs the ground truth"))
        kwargs["truth"] = truth
    try:
        return cls(**kwargs)
    except ValidationError as exc:
        raise MrisimInputError(
            format_validation_error(exc, _at(where, f"bad parameters for estimator {kind!r}"))
        ) from None
    except (TypeError, ValueError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MrisimInputError(
            _at(where, f"bad parameters for estimator {kind!r}: {message}")
        ) from None
