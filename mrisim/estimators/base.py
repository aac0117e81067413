"""The estimator plug-in contract and the registry of estimators by name.

An estimator is a filterpy-like object: ``reset(setup)`` once, then for each
spoke ``update(sample)`` for every tracker sample that has arrived, then
``predict(t_s)`` for the pose expected at the spoke's time.

Built-ins register themselves with :func:`register`. Third-party estimators
come in through the ``mrisim.estimators`` entry-point group, or as a
``"package.module:ClassName"`` reference in a scenario.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any, Protocol, runtime_checkable

from mrisim.errors import MrisimInputError
from mrisim.pose import Pose
from mrisim.tracking import MotionTrajectory, TrackerSample, TrackerSetup

__all__ = [
    "Estimator",
    "register",
    "registered_names",
    "resolve_estimator",
    "build_estimator",
    "ENTRY_POINT_GROUP",
]

ENTRY_POINT_GROUP = "mrisim.estimators"


@runtime_checkable
class Estimator(Protocol):
    """One sample in, one pose out.

    Attributes
    ----------
    name : str
        Short name, used in results.
    needs_truth : bool, optional
        If a class sets it to True (only the oracle should), the simulator
        passes the ground-truth trajectory to its constructor as ``truth=``.
    """

    name: str

    def reset(self, setup: TrackerSetup) -> None:
        """Forget everything; take the reference geometry, noise and timing."""
        ...

    def update(self, sample: TrackerSample) -> None:
        """Take one arrived sample (NaN entries are missing data)."""
        ...

    def predict(self, t_s: float) -> Pose:
        """Pose expected at time ``t_s``; ``R`` in SO(3), never NaN."""
        ...


_REGISTRY: dict[str, Callable[..., Estimator]] = {}


def register(name: str) -> Callable[[type], type]:
    """Class decorator that registers a built-in estimator under ``name``."""

    def decorate(cls: type) -> type:
        _REGISTRY[name] = cls
        return cls

    return decorate


def _load_builtins() -> None:
    # Importing the modules runs their @register decorators.
    from mrisim.estimators import builtin  # noqa: F401


def _entry_point_estimators() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def registered_names() -> list[str]:
    """Names of the built-in and entry-point estimators, sorted."""
    _load_builtins()
    return sorted(set(_REGISTRY) | set(_entry_point_estimators()))


def resolve_estimator(kind: str, *, where: str = "estimator") -> Callable[..., Estimator]:
    """The estimator class for a registered name or a ``module:Class`` reference.

    Raises
    ------
    MrisimInputError
        If the name is unknown or the reference cannot be imported.
    """
    _load_builtins()
    if kind in _REGISTRY:
        return _REGISTRY[kind]
    eps = _entry_point_estimators()
    if kind in eps:
        return eps[kind].load()
    if ":" in kind:
        module_name, _, attr = kind.partition(":")
        try:
            module = importlib.import_module(module_name)
            return getattr(module, attr)
        except (ImportError, AttributeError) as exc:
            raise MrisimInputError(f"{where}: cannot import estimator {kind!r} ({exc})") from None
    allowed = ", ".join(registered_names())
    raise MrisimInputError(
        f"{where}: unknown estimator {kind!r}; allowed: {allowed}, or 'package.module:Class'"
    )


def build_estimator(
    kind: str,
    params: dict[str, Any] | None = None,
    *,
    truth: MotionTrajectory | None = None,
    where: str = "estimator",
) -> Estimator:
    """Instantiate an estimator with keyword parameters from a scenario.

    Parameters
    ----------
    kind : str
        Registered name or ``module:Class``.
    params : dict, optional
        Constructor keywords.
    truth : MotionTrajectory, optional
        Ground truth, passed as ``truth=`` only to classes with
        ``needs_truth = True``.
    where : str
        Location for error messages (file and field).
    """
    cls = resolve_estimator(kind, where=where)
    kwargs = dict(params or {})
    if getattr(cls, "needs_truth", False):
        if truth is None:
            raise MrisimInputError(f"{where}: estimator {kind!r} needs the ground truth")
        kwargs["truth"] = truth
    try:
        est = cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise MrisimInputError(f"{where}: bad parameters for estimator {kind!r}: {exc}") from None
    for method in ("reset", "update", "predict"):
        if not callable(getattr(est, method, None)):
            raise MrisimInputError(f"{where}: {kind!r} has no {method}() method")
    return est
