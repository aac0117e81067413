"""The hybrid pass corrects a spoke only by what the smoother's uncertainty supports: the
shrinkage against hand values, the residual covariance of a point fit against its closed
form, the oracle's hybrid image its prospective one, and a well-corrected estimator's
hybrid no worse than its prospective image (paired seeds)."""

import copy

import numpy as np
import pytest

from mrisim.phantom.files import load_phantom
from mrisim.recon.spoke_correction import SHRINK_CHI2, ResidualMotion, supported_correction
from mrisim.run.builder import run_scenario
from mrisim.run.hybrid import residual_covariance
from mrisim.scanner.spoke_physics import PlanarPhysics
from mrisim.scenario import parse_scenario
from mrisim.tracker.samples import TrackerSetup


def _residual(theta, shift):
    n = len(theta)
    zeros = np.zeros(n)
    return ResidualMotion(np.asarray(theta, float), np.asarray(shift, float), zeros, zeros, zeros)


def test_shrinkage_by_hand():
    sigma = 1e-3
    res = _residual([0.0, 0.01, 0.001, 0.0], [[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0.02, 5.0]])
    cov = np.broadcast_to(sigma**2 * np.eye(3), (4, 3, 3))
    f = supported_correction(res, cov)
    # m^2 = 0, 100, 1, 400 (the z shift is not in-plane)
    np.testing.assert_allclose(f, [0.0, 1 - SHRINK_CHI2 / 100, 0.0, 1 - SHRINK_CHI2 / 400])
    assert SHRINK_CHI2 == pytest.approx(11.345, abs=1e-3)  # chi2(3) 99 % quantile


def test_residual_covariance_of_a_centred_point_fit():
    """Four points (+-a, +-a, 0), no vectors: var(theta) = s^2 / (8 a^2), var(dx) = s^2 / 4."""
    a, s = 40.0, 0.2
    points = np.array([[a, a, -a, -a], [a, -a, a, -a], [0.0, 0.0, 0.0, 0.0]])
    setup = TrackerSetup(points, np.zeros((3, 0)), s, 0.0, 0.005, 0.0)
    physics = PlanarPhysics(load_phantom("acr_slice1"))
    eye = np.broadcast_to(np.eye(3), (2, 3, 3)).copy()
    cov = residual_covariance(physics, setup, eye, np.zeros((2, 3)), eye, np.zeros((2, 3)))
    expected = np.diag([s**2 / (8 * a**2), s**2 / 4, s**2 / 4])
    np.testing.assert_allclose(cov, np.broadcast_to(expected, (2, 3, 3)), rtol=1e-6, atol=1e-14)


PAIRED = {
    "name": "support",
    "seed": 0,
    "image": {"n": 48, "fov_mm": 250.0},
    "acquisition": {"n_spokes": 76, "tr_ms": 5.0, "ordering": "golden", "snr": 40.0},
    "motion": [
        {
            "type": "nod",
            "axis": "z",
            "amplitude_deg": 4.0,
            "onset_s": 0.05,
            "duration_s": 0.3,
            "translation_mm": [2.0, -1.0, 0.0],
        }
    ],
    # a noisy tracker: the smoothed poses are no better than the prospective ones
    "tracker": {"sigma_mm": 0.3, "sigma_vectors": 0.03, "latency_ms": 0.0},
    "retrospective": {"enabled": True},
    "estimators": ["oracle", "static"],
}


def test_the_oracles_hybrid_image_is_its_prospective_one():
    data = copy.deepcopy(PAIRED)
    data["image"]["n"], data["acquisition"]["n_spokes"] = 32, 51
    run = run_scenario(parse_scenario(data))
    assert run.inputs.reconstructor.method == "cg"  # the hybrid's default
    oracle = run.estimators["oracle"]
    np.testing.assert_array_equal(oracle.hybrid.image, oracle.image)
    assert not np.any(oracle.hybrid.correction_factor)
    assert oracle.hybrid.nrmse == oracle.nrmse
    static = run.estimators["static"].hybrid
    assert static.correction_in_plane_deg.shape == (51,)
    assert static.correction_shift_mm.shape == (51, 2)
    assert np.all((static.correction_factor >= 0) & (static.correction_factor < 1))


@pytest.mark.slow
def test_a_well_corrected_estimator_is_not_made_worse():
    """Paired seeds: the hybrid of the static fit of a noisy tracker is within a tenth of
    the noise floor of its prospective image (measured +0.002, -0.014, -0.004 of the floor
    0.074; correcting every residual in full: -0.027, -0.012, -0.048)."""
    excess = []
    for seed in (0, 1, 2):
        data = copy.deepcopy(PAIRED)
        data["seed"] = seed
        run = run_scenario(parse_scenario(data))
        static = run.estimators["static"]
        excess.append((static.hybrid.nrmse - static.nrmse) / run.noise_floor.nrmse)
    assert max(excess) <= 0.1, excess
