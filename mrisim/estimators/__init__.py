"""Pose estimators: the plug-in contract, the estimator spec, the registry and the built-ins.

The plug-in kit is one import::

    from mrisim.estimators import (
        Estimator, EstimatorParams, Pose, TrackerSample, TrackerSetup, check_estimator,
    )

Importing this package is cheap: the built-ins are a table of ``module:Class``
references (:data:`~mrisim.estimators.registry.BUILTINS`), imported when an
estimator is built.
"""

from mrisim.estimators.check import check_estimator
from mrisim.estimators.contract import Estimator
from mrisim.estimators.params import EstimatorParams
from mrisim.estimators.registry import estimator_class, registered_names
from mrisim.estimators.spec import EstimatorSpec, build_estimator
from mrisim.geometry.pose import Pose
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = [
    "Estimator",
    "EstimatorParams",
    "EstimatorSpec",
    "Pose",
    "TrackerSample",
    "TrackerSetup",
    "build_estimator",
    "check_estimator",
    "estimator_class",
    "registered_names",
]
