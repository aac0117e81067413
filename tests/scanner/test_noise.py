"""Thermal noise: the drawn noise against the requested sigma and coil correlation, the
measured image SNR against the requested SNR, paired and independent realisations."""

import copy

import numpy as np
import pytest

from mrisim.run.builder import run_scenario
from mrisim.run.metrics import nrmse
from mrisim.scanner.noise import ThermalNoise, element_correlation, signal_mask
from mrisim.scenario import parse_scenario

STILL = {
    "name": "noisy",
    "seed": 5,
    "image": {"n": 64, "fov_mm": 250.0},
    "acquisition": {"n_spokes": 101, "tr_ms": 5.0, "ordering": "golden"},
    "estimators": ["oracle", "none"],
}


def _run(changes):
    data = copy.deepcopy(STILL)
    for key, block in changes.items():
        data.setdefault(key, {}).update(block)
    return run_scenario(parse_scenario(data))


def test_kspace_noise_has_the_requested_sigma_and_correlation():
    positions = np.array([[np.cos(a), np.sin(a), 0.0] for a in np.arange(4) * np.pi / 2]) * 180
    corr = element_correlation(positions, 0.3)
    # neighbours at distance d_adj: 0.3; opposite elements at sqrt(2) d_adj: 0.3^sqrt(2)
    assert corr[0, 1] == pytest.approx(0.3) and corr[0, 2] == pytest.approx(0.3 ** np.sqrt(2))
    assert np.all(np.linalg.eigvalsh(corr) > 0)
    noise = ThermalNoise(0.7, corr, entropy=12345)
    n = noise.realisation(0, (400, 256))
    assert n.shape == (4, 400, 256)
    for part in (n.real, n.imag):
        flat = part.reshape(4, -1)
        np.testing.assert_allclose(flat.std(axis=1), 0.7, rtol=0.01)
        np.testing.assert_allclose(np.corrcoef(flat), corr, atol=0.01)
    # real and imaginary parts independent
    assert abs(np.corrcoef(n.real.ravel(), n.imag.ravel())[0, 1]) < 0.01
    # same index, same noise; another index or stream, other noise
    np.testing.assert_array_equal(n, noise.realisation(0, (400, 256)))
    assert not np.allclose(n, noise.realisation(1, (400, 256)))
    assert not np.allclose(n, noise.realisation(0, (400, 256), stream=1))


def test_noise_sigma_reaches_the_recorded_kspace():
    clean = _run({})
    noisy = _run({"acquisition": {"noise_sigma": 2.0}})
    diff = noisy.estimators["none"].acquisition.kspace - clean.estimators["none"].acquisition.kspace
    assert diff.real.std() == pytest.approx(2.0, rel=0.02)
    assert diff.imag.std() == pytest.approx(2.0, rel=0.02)
    np.testing.assert_array_equal(noisy.gold_kspace, clean.gold_kspace)  # gold stays noise-free


@pytest.mark.parametrize("coils", [None, {"count": 4, "noise_correlation": 0.2}])
def test_measured_image_snr_is_the_requested_one(coils):
    changes = {"acquisition": {"snr": 25.0}}
    if coils is not None:
        changes["acquisition"]["coils"] = coils
    run = _run(changes)
    prep = run.inputs
    chain, combiner, recon = prep.receive, prep.combiner, prep.reconstructor
    noise = chain.thermal_noise(run.noise_sigma)
    mask = signal_mask(prep.phantom.image(64, 250.0))
    reference = combiner.reference_image(recon, run.gold_kspace)
    shape = prep.kx.shape
    # Monte Carlo: the reconstructed noise of 12 realisations, measured in the signal region
    sq = []
    for index in range(12):
        n = noise.realisation(index, shape)
        image = combiner.reference_image(recon, n[0] if chain.coils is None else n)
        sq.append(np.mean(image.real[mask] ** 2))
        sq.append(np.mean(image.imag[mask] ** 2))
    measured = np.mean(np.abs(reference[mask])) / np.sqrt(np.mean(sq))
    assert measured == pytest.approx(25.0, rel=0.03)
    assert run.metrics_json()["noise"]["snr"] == 25.0


def test_paired_noise_makes_the_oracle_the_noise_floor():
    run = _run({"acquisition": {"snr": 30.0}})
    floor = run.noise_floor
    assert floor is not None and floor.nrmse > 0.01
    # planar model, one coil: the oracle records the gold standard, plus the shared noise
    assert run.estimators["oracle"].nrmse == floor.nrmse
    assert run.metrics_json()["noise_floor"]["nrmse"] == floor.nrmse
    independent = _run({"acquisition": {"snr": 30.0, "noise_pairing": "independent"}})
    oracle = independent.estimators["oracle"].nrmse
    assert oracle != floor.nrmse and oracle == pytest.approx(floor.nrmse, rel=0.1)
    # both estimators' noise differs when independent, not when paired
    paired_diff = run.estimators["none"].image - run.estimators["oracle"].image
    assert nrmse(paired_diff + run.gold_image, run.gold_image) < 1e-12  # no motion: equal images
    indep_diff = independent.estimators["none"].image - independent.estimators["oracle"].image
    assert nrmse(indep_diff + run.gold_image, run.gold_image) > 0.01


def test_noise_off_keeps_the_run_unchanged():
    plain = _run({})
    zero = _run({"acquisition": {"noise_sigma": 0.0, "coils": {"count": 1, "model": "uniform"}}})
    for label in plain.estimators:
        np.testing.assert_array_equal(plain.estimators[label].image, zero.estimators[label].image)
    assert "noise" not in zero.metrics_json()
