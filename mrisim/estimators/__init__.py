"""Pose estimators: the plug-in contract, the registry and the built-ins."""

from mrisim.estimators.base import (
    Estimator,
    build_estimator,
    register,
    registered_names,
    resolve_estimator,
)

__all__ = ["Estimator", "build_estimator", "register", "registered_names", "resolve_estimator"]
