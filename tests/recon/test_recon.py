"""NUFFT operator and reconstruction against brute-force sums and the rendered phantom.

Bounds on the ACR reconstructions were measured (n = 256, FOV 250 mm, 403
sequential spokes, 2x readout oversampling; see the module docstring of
mrisim.recon.nufft) and are set at about twice the measured value. What remains is
not an error of the operator: a radial acquisition samples only the disk
|k| <= k_max, so even the ideal reconstruction is the phantom convolved with a
jinc, and its ringing next to every edge and hole (Gibbs) is what the NRMSE
inside the eroded water mask measures.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from mrisim.geometry.grid import pixel_grid_mm
from mrisim.phantom.files import load_phantom
from mrisim.recon.nufft import NufftOperator, Reconstructor
from mrisim.scanner.trajectory import RadialTrajectory, nyquist_spokes


def _random_k(rng: np.random.Generator, size: int, n: int, fov_mm: float) -> tuple:
    k_max = n / (2 * fov_mm)
    return rng.uniform(-k_max, k_max, size), rng.uniform(-k_max, k_max, size)


def test_adjoint_dot_product():
    rng = np.random.default_rng(11)
    n, fov = 32, 120.0
    kx, ky = _random_k(rng, 700, n, fov)
    op = NufftOperator(kx, ky, n=n, fov_mm=fov)
    x = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    y = rng.normal(size=700) + 1j * rng.normal(size=700)
    lhs = np.vdot(y, op.forward(x))  # <A x, y>
    rhs = np.vdot(op.adjoint(y), x)  # <x, A^H y>
    assert abs(lhs - rhs) <= 1e-10 * abs(lhs)


def test_forward_and_adjoint_against_brute_force_dft():
    rng = np.random.default_rng(12)
    n, fov = 16, 64.0
    d = fov / n
    kx, ky = _random_k(rng, 40, n, fov)
    op = NufftOperator(kx.reshape(5, 8), ky.reshape(5, 8), n=n, fov_mm=fov)
    img = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    xx, yy = pixel_grid_mm(n, fov)
    phase = np.exp(-2j * np.pi * (kx[:, None, None] * xx + ky[:, None, None] * yy))
    dft = d**2 * np.sum(phase * img, axis=(1, 2))
    got = op.forward(img)
    assert got.shape == (5, 8)
    np.testing.assert_allclose(got.ravel(), dft, rtol=0, atol=1e-8 * np.abs(dft).max())
    data = rng.normal(size=40) + 1j * rng.normal(size=40)
    adj = d**2 * np.sum(np.conj(phase) * data[:, None, None], axis=0)
    np.testing.assert_allclose(op.adjoint(data), adj, rtol=0, atol=1e-8 * np.abs(adj).max())


def test_forward_of_sampled_gaussian_matches_continuous_ft():
    """D^2 scale, axis mapping and shift sign: a band-limited blob off the centre."""
    n, fov, sigma, (x0, y0) = 128, 256.0, 8.0, (20.0, -10.0)
    xx, yy = pixel_grid_mm(n, fov)
    img = np.exp(-((xx - x0) ** 2 + (yy - y0) ** 2) / (2 * sigma**2))
    traj = RadialTrajectory(n_spokes=12, n=n, fov_mm=fov)
    kx, ky = traj.kspace_nominal()
    exact = (
        2
        * np.pi
        * sigma**2
        * np.exp(-2 * np.pi**2 * sigma**2 * (kx**2 + ky**2))
        * np.exp(-2j * np.pi * (kx * x0 + ky * y0))
    )
    got = NufftOperator(kx, ky, n=n, fov_mm=fov).forward(img)
    np.testing.assert_allclose(got, exact, rtol=0, atol=1e-8 * 2 * np.pi * sigma**2)


def test_cg_recovers_a_band_limited_image():
    """Data of an image inside the sampled band: CG reproduces it, the adjoint nearly."""
    n, fov, sigma = 64, 128.0, 6.0
    xx, yy = pixel_grid_mm(n, fov)
    img = np.exp(-((xx - 10) ** 2 + (yy + 5) ** 2) / (2 * sigma**2)) - 0.5 * np.exp(
        -((xx + 15) ** 2 + (yy - 20) ** 2) / (2 * (1.5 * sigma) ** 2)
    )
    traj = RadialTrajectory(n_spokes=nyquist_spokes(n), n=n, fov_mm=fov)
    kx, ky = traj.kspace_nominal()
    data = NufftOperator(kx, ky, n=n, fov_mm=fov).forward(img)
    adj = Reconstructor(kx, ky, n=n, fov_mm=fov).reconstruct(data)
    rec = Reconstructor(kx, ky, n=n, fov_mm=fov, method="cg", cg_iterations=30, cg_tol=1e-10)
    cg_img = rec.reconstruct(data)
    err_adj = np.linalg.norm(adj - img) / np.linalg.norm(img)
    err_cg = np.linalg.norm(cg_img - img) / np.linalg.norm(img)
    assert err_adj < 0.02
    assert err_cg < 1e-4 and err_cg < err_adj / 100
    assert rec.last_iterations >= 1


# --------------------------------------------------------------------------------------
# The ACR phantom, motion-free, fully sampled, analytic data
# --------------------------------------------------------------------------------------

N, FOV = 256, 250.0


@pytest.fixture(scope="module")
def acr():
    ph = load_phantom("acr_slice1")
    ref = ph.image(N, FOV, supersample=8)
    # pure water, 3 pixels (about 3 mm) away from every edge, hole and insert
    mask = ndimage.binary_erosion(np.isclose(ref, 1.0), iterations=3)
    traj = RadialTrajectory(n_spokes=nyquist_spokes(N), n=N, fov_mm=FOV)
    kx, ky = traj.kspace_nominal()
    return ph, ref, mask, kx, ky, ph.kspace(kx, ky)


def _scores(img, ref, mask):
    nrmse = np.linalg.norm((img - ref)[mask]) / np.linalg.norm(ref[mask])
    return nrmse, img.real[mask].mean()


def test_adjoint_recon_matches_phantom(acr):
    _, ref, mask, kx, ky, data = acr
    img = Reconstructor(kx, ky, n=N, fov_mm=FOV).reconstruct(data)
    assert img.shape == (N, N) and img.dtype == np.complex128
    nrmse, mean = _scores(img, ref, mask)
    assert nrmse < 0.02  # measured 0.009
    assert mean == pytest.approx(1.0, abs=0.02)  # measured 0.9975
    assert mean == pytest.approx(1.0, abs=0.005)
    # outside the phantom (corner of the FOV) the image is empty
    assert abs(img[:20, :20].real.mean()) < 0.01


def test_cg_recon_matches_phantom_at_least_as_well(acr):
    _, ref, mask, kx, ky, data = acr
    adj = Reconstructor(kx, ky, n=N, fov_mm=FOV).reconstruct(data)
    rec = Reconstructor(kx, ky, n=N, fov_mm=FOV, method="cg", cg_iterations=5)
    img = rec.reconstruct(data)
    nrmse, mean = _scores(img, ref, mask)
    nrmse_adj, _ = _scores(adj, ref, mask)
    assert nrmse < 0.015  # measured 0.0086
    assert nrmse <= nrmse_adj
    assert mean == pytest.approx(1.0, abs=0.002)  # measured 0.9997
    assert rec.last_iterations == 5


def test_pipe_menon_recon_matches_phantom(acr):
    _, ref, mask, kx, ky, data = acr
    img = Reconstructor(kx, ky, n=N, fov_mm=FOV, density="pipe_menon").reconstruct(data)
    nrmse, mean = _scores(img, ref, mask)
    assert nrmse < 0.025  # measured 0.012
    assert mean == pytest.approx(1.0, abs=0.02)


def test_pipe_menon_beats_ramp_for_golden_angle():
    """The analytic ramp assumes evenly spread angles; golden-angle spokes are not."""
    n = 128
    ph = load_phantom("acr_slice1")
    ref = ph.image(n, FOV, supersample=4)
    mask = ndimage.binary_erosion(np.isclose(ref, 1.0), iterations=3)
    traj = RadialTrajectory(n_spokes=nyquist_spokes(n), n=n, fov_mm=FOV, ordering="golden")
    kx, ky = traj.kspace_nominal()
    data = ph.kspace(kx, ky)
    ramp = Reconstructor(kx, ky, n=n, fov_mm=FOV).reconstruct(data)
    pm = Reconstructor(kx, ky, n=n, fov_mm=FOV, density="pipe_menon").reconstruct(data)
    assert _scores(pm, ref, mask)[0] < _scores(ramp, ref, mask)[0]


def test_bad_reconstructor_options():
    kx = np.zeros((2, 8))
    with pytest.raises(ValueError, match="method"):
        Reconstructor(kx, kx, n=8, fov_mm=10.0, method="sense")
    with pytest.raises(ValueError, match="density"):
        Reconstructor(kx + np.arange(8) * 0.01, kx, n=8, fov_mm=10.0, density="bogus")
    op = NufftOperator(kx, kx, n=8, fov_mm=10.0)
    with pytest.raises(ValueError, match="shape"):
        op.forward(np.zeros((4, 4)))
