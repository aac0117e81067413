"""The estimator registry and spec: built-ins, entry points, module:Class, typed parameters."""

import subprocess
import sys
from importlib.metadata import EntryPoint

import pytest

import mrisim.estimators.registry as registry
from mrisim.errors import MrisimInputError
from mrisim.estimators import EstimatorSpec, build_estimator, estimator_class, registered_names
from mrisim.estimators.registry import BUILTINS, params_model


def test_builtins_are_registered():
    assert {"oracle", "none", "static", "ukf", "kalman_cv", "hankel"} <= set(registered_names())


@pytest.mark.parametrize("name", sorted(BUILTINS))
def test_every_builtin_resolves_to_a_class_with_its_params_model(name):
    cls = estimator_class(name)
    assert cls.name == name
    assert cls.Params is params_model(name)


def test_naming_the_estimators_imports_no_heavy_module():
    code = (
        "import sys, mrisim.estimators as e; e.registered_names();"
        "from mrisim.scenario import parse_scenario;"
        "parse_scenario({'estimators': ['hankel', 'ukf', 'kalman_cv', 'static', 'oracle']});"
        "print(' '.join(m for m in ('numba', 'filterpy', 'finufft', 'matplotlib', 'h5py')"
        " if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_entry_point_group_is_searched(monkeypatch):
    fake = EntryPoint(
        name="first_sample", value="plugin_estimator:FirstSample", group=registry.ENTRY_POINT_GROUP
    )
    monkeypatch.setattr(
        registry, "entry_points", lambda group: [fake] if group == fake.group else []
    )
    assert "first_sample" in registered_names()
    est = build_estimator({"kind": "first_sample", "params": {"scale": 2.0}})
    assert est.scale == 2.0


def test_module_class_and_errors():
    assert estimator_class("plugin_estimator:FirstSample").__name__ == "FirstSample"
    with pytest.raises(MrisimInputError, match="cannot import"):
        estimator_class("plugin_estimator:Nope", where="f.yaml: estimators[0].kind")
    with pytest.raises(MrisimInputError, match="unknown estimator 'kalmanish'; allowed: "):
        estimator_class("kalmanish")
    with pytest.raises(MrisimInputError, match="needs the ground truth"):
        build_estimator("oracle")
    with pytest.raises(MrisimInputError, match=r"params.window: unknown key"):
        build_estimator({"kind": "static", "params": {"window": 3}})


@pytest.mark.parametrize(
    "kind",
    ["os:system", "subprocess:run", "builtins:print", "plugin_estimator:NOT_A_CLASS"],
)
def test_a_reference_that_is_not_an_estimator_class_is_refused_before_any_call(kind):
    with pytest.raises(ValueError, match="is not an estimator class"):
        EstimatorSpec.model_validate({"kind": kind, "params": {"command": "echo hacked"}})


def test_typed_parameters_are_checked_and_resolved():
    spec = EstimatorSpec.model_validate("hankel")
    assert spec.params["window"] == 30 and spec.params["solver"] == "active"
    assert (
        EstimatorSpec.model_validate({"kind": "hankel", "params": {"window": 10}}).params["window"]
        == 10
    )
    with pytest.raises(ValueError, match="must be even"):
        EstimatorSpec.model_validate({"kind": "hankel", "params": {"window": 11}})
    # plain-keyword plug-ins get their signature's defaults filled in
    plain = EstimatorSpec.model_validate("plugin_estimator:FirstSample")
    assert plain.params == {"scale": 1.0} and plain.label == "first_sample"
    with pytest.raises(ValueError, match="unknown parameter 'w'"):
        EstimatorSpec.model_validate({"kind": "plugin_estimator:FirstSample", "params": {"w": 1}})


def test_estimator_is_accepted_for_kind_and_with_params_revalidates():
    spec = EstimatorSpec.model_validate({"estimator": "ukf", "name": "u"})
    assert spec.kind == "ukf" and spec.label == "u"
    assert spec.with_params(nu=1e-6).params["nu"] == 1e-6
    with pytest.raises(ValueError, match="nu"):
        spec.with_params(nu=-1.0)
