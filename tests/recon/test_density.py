"""Voronoi density compensation against the analytic ramp and hand values."""

import numpy as np
import pytest

from mrisim.recon.density import density_weights, voronoi_weights
from mrisim.recon.nufft import Reconstructor
from mrisim.recon.spoke_correction import moved_density
from mrisim.scanner.trajectory import CENTRE_WEIGHT_FRACTION, RadialTrajectory


def test_voronoi_cells_of_evenly_spread_spokes_are_the_ramp():
    traj = RadialTrajectory(n_spokes=51, n=32, fov_mm=250.0, ordering="sequential")
    kx, ky = traj.kspace_nominal()
    ramp = traj.density_compensation()
    vor = voronoi_weights(kx, ky)
    r = np.hypot(kx, ky)
    dk = traj.dk_per_mm
    inner = (r > 1.5 * dk) & (r < r.max() - 1.5 * dk)
    # away from the centre and the outer ring, the annular sector |k| dk pi / n_spokes
    np.testing.assert_allclose(vor[inner], ramp[inner], rtol=1e-3)  # measured 2e-5
    # the centre: every spoke's centre sample shares one cell, about a disk of diameter dk
    # (a regular 102-gon of apothem dk / 2), split among the spokes: dk^2 dphi / 4 each,
    # the ramp's Euler-Maclaurin centre is dk^2 dphi / 6
    centre = r < 0.5 * dk
    m = 2 * 51
    polygon = m * (dk / 2) ** 2 * np.tan(np.pi / m) / 51
    np.testing.assert_allclose(vor[centre], polygon, rtol=1e-9)
    np.testing.assert_allclose(vor[centre] / ramp[centre], 0.25 / CENTRE_WEIGHT_FRACTION, rtol=1e-3)
    # the outer ring closes at most half a readout step beyond the outermost samples
    assert np.pi * r.max() ** 2 < vor.sum() < np.pi * (r.max() + dk / 2) ** 2


def test_voronoi_weights_are_selectable_and_recomputed_on_moved_spokes():
    traj = RadialTrajectory(n_spokes=21, n=32, fov_mm=250.0, ordering="golden")
    kx, ky = traj.kspace_nominal()
    rec = Reconstructor(kx, ky, n=32, fov_mm=250.0, density="voronoi")
    np.testing.assert_array_equal(rec.weights, voronoi_weights(kx, ky).ravel())
    np.testing.assert_array_equal(
        density_weights(kx, ky, method="voronoi", n=32, fov_mm=250.0), voronoi_weights(kx, ky)
    )
    w = rec.weights.reshape(kx.shape)
    same = moved_density(kx, ky, kx.copy(), ky.copy(), w, method="voronoi", n=32, fov_mm=250.0)
    np.testing.assert_array_equal(same, w)  # nothing moved: the nominal weights, bit for bit
    turn = 0.02
    kx2 = np.cos(turn) * kx - np.sin(turn) * ky
    ky2 = np.sin(turn) * kx + np.cos(turn) * ky
    turned = moved_density(kx, ky, kx2, ky2, w, method="voronoi", n=32, fov_mm=250.0)
    # the whole set turned: the same cells (but next to the guard ring, which stays)
    inner = np.hypot(kx, ky) < np.hypot(kx, ky).max() / 2
    np.testing.assert_allclose(turned[inner], w[inner], rtol=1e-8)


def test_bad_voronoi_input():
    with pytest.raises(ValueError, match="distinct"):
        voronoi_weights(np.zeros((2, 4)), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="shape"):
        voronoi_weights(np.zeros(4), np.zeros(4))
