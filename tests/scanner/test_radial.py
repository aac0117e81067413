"""Radial trajectory geometry and density compensation, against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrisim.scanner.trajectory import (
    RadialTrajectory,
    density_compensation,
    golden_angle_rad,
    nyquist_spokes,
)


def test_nyquist_spokes_by_hand():
    assert nyquist_spokes(256) == 403  # pi/2 * 256 = 402.12
    assert nyquist_spokes(128) == 202  # 201.06
    assert nyquist_spokes(2) == 4  # 3.14


def test_sequential_angles_and_readout():
    traj = RadialTrajectory(n_spokes=8, n=16, fov_mm=200.0)
    np.testing.assert_allclose(traj.angles_rad, np.arange(8) * np.pi / 8)
    assert traj.n_readout == 32
    k = traj.readout_k_per_mm
    dk = 1 / (2 * 200.0)
    assert k[0] == pytest.approx(-16 / 400.0)  # -k_max = -n / (2 fov)
    assert k[-1] == pytest.approx(16 / 400.0 - dk)
    assert k[16] == 0.0
    np.testing.assert_allclose(np.diff(k), dk)
    omega = 2 * np.pi * k * (200.0 / 16)
    assert omega.min() >= -np.pi * (1 + 1e-12) and omega.max() < np.pi


def test_kspace_nominal_directions():
    traj = RadialTrajectory(n_spokes=3, n=8, fov_mm=100.0)
    kx, ky = traj.kspace_nominal()
    assert kx.shape == ky.shape == (3, 16)
    for s, phi in enumerate(traj.angles_rad):
        np.testing.assert_allclose(kx[s], traj.readout_k_per_mm * math.cos(phi), atol=1e-15)
        np.testing.assert_allclose(ky[s], traj.readout_k_per_mm * math.sin(phi), atol=1e-15)


@pytest.mark.parametrize(
    ("ordering", "tiny_n", "step_deg"),
    [
        ("golden", None, 111.246),
        ("tiny_golden", 2, 68.754),
        ("tiny_golden", 3, 49.751),
        ("tiny_golden", None, 180 / (1.6180339887 + 4)),
    ],
)
def test_golden_orderings(ordering, tiny_n, step_deg):
    traj = RadialTrajectory(n_spokes=5, n=8, fov_mm=100.0, ordering=ordering, tiny_golden_n=tiny_n)
    expected = np.mod(np.arange(5) * step_deg, 180.0)
    np.testing.assert_allclose(np.degrees(traj.angles_rad), expected, atol=2e-3 * 5)
    assert np.all((traj.angles_rad >= 0) & (traj.angles_rad < np.pi))


def test_golden_angle_value():
    assert math.degrees(golden_angle_rad()) == pytest.approx(111.2461, abs=1e-4)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_spokes": 0, "n": 8, "fov_mm": 1.0},
        {"n_spokes": 4, "n": 7, "fov_mm": 1.0},
        {"n_spokes": 4, "n": 8, "fov_mm": -1.0},
        {"n_spokes": 4, "n": 8, "fov_mm": 1.0, "ordering": "random"},
        {"n_spokes": 4, "n": 8, "fov_mm": 1.0, "oversampling": 0},
        {"n_spokes": 4, "n": 8, "fov_mm": 1.0, "ordering": "tiny_golden", "tiny_golden_n": 0},
    ],
)
def test_invalid_trajectories(kwargs):
    with pytest.raises(ValueError):
        RadialTrajectory(**kwargs)


def test_ramp_weights_by_hand():
    """w = |k| dk pi/Ns, centre dk^2 pi/(6 Ns); sum = pi (k_max^2 + dk^2 / 6)."""
    n, fov, ns = 16, 160.0, 30
    traj = RadialTrajectory(n_spokes=ns, n=n, fov_mm=fov)
    kx, ky = traj.kspace_nominal()
    w = density_compensation(kx, ky, method="ramp", n=n, fov_mm=fov)
    dk, k_max = 1 / (2 * fov), n / (2 * fov)
    dphi = np.pi / ns
    assert w.shape == kx.shape
    assert w[0, 16] == pytest.approx(dk**2 * dphi / 6)  # the centre sample
    assert w[0, 17] == pytest.approx(dk * dk * dphi)  # |k| = dk
    assert w[0, 0] == pytest.approx(k_max * dk * dphi)
    # sum over m = -M..M-1 of |m| is M^2 with M = k_max / dk, so sum w = pi k_max^2 + centre
    assert w.sum() == pytest.approx(np.pi * (k_max**2 + dk**2 / 6), rel=1e-12)


@pytest.mark.parametrize("ordering", ["sequential", "golden"])
def test_pipe_menon_weights_positive_and_normalised(ordering):
    n, fov = 32, 200.0
    traj = RadialTrajectory(n_spokes=nyquist_spokes(n), n=n, fov_mm=fov, ordering=ordering)
    kx, ky = traj.kspace_nominal()
    w = density_compensation(kx, ky, method="pipe_menon", n=n, fov_mm=fov, iterations=10)
    assert w.shape == kx.shape
    assert np.all(np.isfinite(w)) and np.all(w > 0)
    k_max = n / (2 * fov)
    assert w.sum() == pytest.approx(np.pi * k_max**2, rel=0.03)
    # interior samples (away from the centre and the edge) are close to the area element
    ramp = density_compensation(kx, ky, method="ramp", n=n, fov_mm=fov)
    interior = (np.hypot(kx, ky) > 0.2 * k_max) & (np.hypot(kx, ky) < 0.7 * k_max)
    ratio = w[interior] / ramp[interior]
    if ordering == "sequential":
        assert np.median(ratio) == pytest.approx(1.0, abs=0.02)


def test_density_errors():
    kx = np.zeros((2, 4))
    with pytest.raises(ValueError, match="density method"):
        density_compensation(kx, kx, method="voronoi", n=8, fov_mm=1.0)
    with pytest.raises(ValueError, match="shape"):
        density_compensation(kx.ravel(), kx.ravel(), method="ramp", n=8, fov_mm=1.0)
