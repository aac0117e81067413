"""Coil combination against hand computations."""

import numpy as np
import pytest

from mrisim.recon.coil_combination import combine_coils, sense_weights
from mrisim.scanner.noise import image_noise_std


def test_sense_returns_the_object_and_rss_its_weighted_magnitude():
    rng = np.random.default_rng(0)
    maps = rng.normal(size=(3, 4, 4)) + 1j * rng.normal(size=(3, 4, 4))
    obj = rng.normal(size=(4, 4)) + 1j * rng.normal(size=(4, 4))
    corr = np.array([[1.0, 0.3, 0.1], [0.3, 1.0, 0.3], [0.1, 0.3, 1.0]])
    coils = maps * obj
    sense = combine_coils(coils, method="sense", weights=sense_weights(maps, corr))
    np.testing.assert_allclose(sense, obj, rtol=1e-12)
    rss = combine_coils(coils, method="rss")
    np.testing.assert_allclose(rss, np.sqrt(np.sum(np.abs(maps) ** 2, axis=0)) * np.abs(obj))


def test_sense_weights_minimise_the_noise():
    # Roemer: among unbiased combinations (u^H s = 1) the noise u^H C u is least for
    # u = C^-1 s / (s^H C^-1 s), where it is 1 / (s^H C^-1 s).
    s = np.array([1.0 + 0.5j, 0.3 - 0.2j])[:, None, None]
    corr = np.array([[1.0, 0.4], [0.4, 1.0]])
    u = sense_weights(s, corr)[:, 0, 0]
    assert np.vdot(u, s[:, 0, 0]) == pytest.approx(1.0)
    best = np.real(np.vdot(u, corr @ u))
    cinv_s = np.linalg.solve(corr, s[:, 0, 0])
    assert best == pytest.approx(1.0 / np.real(np.vdot(s[:, 0, 0], cinv_s)))
    other = s[:, 0, 0] / np.vdot(s[:, 0, 0], s[:, 0, 0])  # matched filter, ignores C
    assert np.real(np.vdot(other, corr @ other)) > best
    w = np.array([0.5, 2.0])
    std = image_noise_std(w, sense_weights(s, corr), corr)
    assert std[0, 0] == pytest.approx(np.sqrt(np.sum(w**2) * best))
    assert float(image_noise_std(w)) == pytest.approx(np.sqrt(4.25))
