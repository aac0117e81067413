"""Checks for estimator authors, under their user-facing name.

:func:`check_estimator` and :func:`generated_tracker_data` live in
:mod:`mrisim.estimators.check` (so that the plug-in kit is one import,
``from mrisim.estimators import check_estimator``); this module re-exports
them::

    from mrisim.testing import check_estimator
    check_estimator("hankel")
"""

from mrisim.estimators.check import TrackerData, check_estimator, generated_tracker_data

__all__ = ["check_estimator", "generated_tracker_data", "TrackerData"]
