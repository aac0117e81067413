"""A run's estimators in worker processes: the same result bit for bit, failures their own."""

from __future__ import annotations

import copy
import os
import textwrap

import numpy as np
import pytest

from mrisim.run.builder import POOL_MIN_SAMPLES, run_scenario, run_workers
from mrisim.scenario import parse_scenario

PLUGIN = textwrap.dedent(
    """
    from mrisim.geometry.pose import Pose


    class Raises:
        name = "raises"

        def reset(self, setup):
            pass

        def update(self, sample):
            if sample.t_s >= 0.1:
                raise ValueError("negative variance")

        def predict(self, t_s):
            return Pose.identity()
    """
)

#: Coils, thermal noise and the hybrid pass: every per-estimator draw and pass in play.
SCENARIO = {
    "name": "pool",
    "seed": 3,
    "image": {"n": 32, "fov_mm": 250.0},
    "acquisition": {
        "n_spokes": 51,
        "tr_ms": 5.0,
        "ordering": "golden",
        "coils": {"count": 3, "harmonics": 1, "noise_correlation": 0.1},
        "snr": 40.0,
    },
    "motion": [
        {
            "type": "nod",
            "axis": "z",
            "amplitude_deg": 4.0,
            "onset_s": 0.05,
            "duration_s": 0.15,
            "translation_mm": [1.5, -1.0, 0.5],
        },
    ],  # fmt: skip
    "tracker": {"sigma_mm": 0.1, "sigma_vectors": 0.01},
    "retrospective": {"enabled": True},
    "estimators": ["oracle", "none", "static", "ukf", {"kind": "pool_plugin:Raises"}],
}


def test_estimators_in_two_processes_give_the_serial_run_bit_for_bit(tmp_path):
    (tmp_path / "pool_plugin.py").write_text(PLUGIN)
    scenario = parse_scenario(copy.deepcopy(SCENARIO), source="pool.yaml", base_dir=tmp_path)
    serial = run_scenario(scenario, workers=1)
    pooled = run_scenario(scenario, workers=2)
    assert np.array_equal(serial.gold_image, pooled.gold_image)
    assert serial.noise_floor.nrmse == pooled.noise_floor.nrmse
    assert list(pooled.estimators) == ["oracle", "none", "static", "ukf"]
    for label, ours in pooled.estimators.items():
        theirs = serial.estimators[label]
        assert np.array_equal(ours.acquisition.kspace, theirs.acquisition.kspace), label
        assert np.array_equal(ours.image, theirs.image), label
        assert np.array_equal(ours.hybrid.image, theirs.hybrid.image), label
        assert (ours.nrmse, ours.ssim) == (theirs.nrmse, theirs.ssim), label
    assert pooled.failures["raises"].message == serial.failures["raises"].message
    assert "failed at spoke" in pooled.failures["raises"].message


def test_the_command_line_uses_a_pool_only_where_it_pays():
    small = parse_scenario(copy.deepcopy(SCENARIO))
    samples = 51 * 2 * 32 * 3 * 5  # spokes x readout (oversampling 2) x coils x estimators
    assert samples < POOL_MIN_SAMPLES and run_workers(small) == 1
    assert run_workers(small, 3) == 3 and run_workers(small, 9) == 5  # one per estimator
    big = copy.deepcopy(SCENARIO)
    big["image"]["n"] = 256
    big["acquisition"]["n_spokes"] = 804
    assert run_workers(parse_scenario(big)) == min(os.cpu_count() or 1, 5)


@pytest.mark.parametrize("workers", [1, 2])
def test_one_estimator_runs_in_this_process(workers):
    one = copy.deepcopy(SCENARIO)
    one["estimators"] = ["static"]
    one["retrospective"] = {"enabled": False}
    assert run_workers(parse_scenario(one), workers) == 1
