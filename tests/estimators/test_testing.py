"""check_estimator (mrisim.estimators, alias mrisim.testing): every built-in passes, and each
broken rule is named."""

import numpy as np
import pytest

from mrisim.estimators import check_estimator, registered_names
from mrisim.estimators.check import generated_tracker_data
from mrisim.geometry.pose import Pose


@pytest.mark.parametrize("name", registered_names())
def test_every_registered_estimator_keeps_the_contract(name):
    check_estimator(name)


def test_a_plain_keyword_plugin_class_passes():
    from plugin_estimator import FirstSample

    check_estimator(FirstSample, params={"scale": 2.0})
    check_estimator(FirstSample())


def test_the_generated_data_has_missing_entries_and_empty_samples():
    data = generated_tracker_data()
    y = np.array([s.y for s in data.samples])
    assert np.isnan(y[40:45]).all()
    assert 0 < np.isnan(y[:40]).mean() < 0.2
    assert not y.flags.writeable or not data.samples[0].y.flags.writeable


class _Base:
    name = "broken"

    def reset(self, setup):
        self.b = setup.observation_matrix
        self.pose = Pose.identity()
        self.n = 0

    def update(self, sample):
        self.n += 1

    def predict(self, t_s):
        return self.pose


class _WritesInput(_Base):
    def update(self, sample):
        sample.y[np.isnan(sample.y)] = 0.0


class _PredictAdvances(_Base):
    def predict(self, t_s):
        self.n += 1
        return Pose.from_euler_deg([0, 0, 0.01 * self.n], [0, 0, 0])


class _Random(_Base):
    """Draws an unseeded offset at every reset."""

    def reset(self, setup):
        super().reset(setup)
        self.pose = Pose.from_euler_deg([0, 0, np.random.default_rng().normal()], [0, 0, 0])


class _NanTranslation(_Base):
    def predict(self, t_s):
        return Pose(np.eye(3), [np.nan, 0, 0]) if self.n > 3 else self.pose


class _Reflection(_Base):
    def predict(self, t_s):
        return Pose(np.diag([1.0, 1.0, -1.0]), np.zeros(3))


class _SmoothChangesState(_Base):
    def update(self, sample):
        self.n += 1
        self.pose = Pose.from_euler_deg([0, 0, 0.01 * self.n], [0, 0, 0])

    def smooth(self, setup, samples, times_s):
        self.n = getattr(self, "n", 0) + 100  # breaks "no state change"
        return [Pose.identity() for _ in times_s]


class _SmoothTooShort(_Base):
    def smooth(self, setup, samples, times_s):
        return [Pose.identity()]


class _SmoothNan(_Base):
    def smooth(self, setup, samples, times_s):
        return [Pose(np.eye(3), [np.nan, 0, 0]) for _ in times_s]


class _NoPredict:
    name = "no_predict"

    def reset(self, setup):
        pass

    def update(self, sample):
        pass


@pytest.mark.parametrize(
    ("cls", "rule"),
    [
        (_WritesInput, "inputs are read-only"),
        (_PredictAdvances, "predict does not change state"),
        (_Random, "the same input gives the same output"),
        (_NanTranslation, "poses are finite rigid poses: .*translation is not finite"),
        (_Reflection, "poses are finite rigid poses: .*rotation is not in SO\\(3\\)"),
        (_NoPredict, "has the contract: no predict method"),
        (_SmoothChangesState, "smooth does not change state"),
        (_SmoothTooShort, "smooth gives one pose per time"),
        (_SmoothNan, "smoothed poses are finite rigid poses"),
    ],
)
def test_each_broken_rule_is_named(cls, rule):
    with pytest.raises(AssertionError, match=rule):
        check_estimator(cls)
