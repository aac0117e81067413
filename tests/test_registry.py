"""The estimator registry: built-ins, entry points, module:Class, bad names."""

from importlib.metadata import EntryPoint

import pytest

import mrisim.estimators.base as base
from mrisim.errors import MrisimInputError
from mrisim.estimators import build_estimator, registered_names, resolve_estimator


def test_builtins_are_registered():
    assert {"oracle", "none", "static", "ukf", "kalman_cv", "hankel"} <= set(registered_names())


def test_entry_point_group_is_searched(monkeypatch):
    fake = EntryPoint(
        name="first_sample", value="plugin_estimator:FirstSample", group=base.ENTRY_POINT_GROUP
    )
    monkeypatch.setattr(base, "entry_points", lambda group: [fake] if group == fake.group else [])
    assert "first_sample" in registered_names()
    est = build_estimator("first_sample", {"scale": 2.0})
    assert est.scale == 2.0


def test_module_class_and_errors():
    assert resolve_estimator("plugin_estimator:FirstSample").__name__ == "FirstSample"
    with pytest.raises(MrisimInputError, match="cannot import"):
        resolve_estimator("plugin_estimator:Nope", where="f.yaml: estimators[0].kind")
    with pytest.raises(MrisimInputError, match="unknown estimator 'kalmanish'; allowed: "):
        resolve_estimator("kalmanish")
    with pytest.raises(MrisimInputError, match="needs the ground truth"):
        build_estimator("oracle")
    with pytest.raises(MrisimInputError, match="bad parameters for estimator 'static'"):
        build_estimator("static", {"window": 3})
