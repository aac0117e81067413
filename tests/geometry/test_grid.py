"""The image-grid convention, checked by hand and against a direct DFT with finufft's modes."""

from __future__ import annotations

import numpy as np
import pytest

from mrisim.geometry.grid import (
    check_matrix_size,
    image_to_modes,
    modes_to_image,
    pixel_centres_mm,
    pixel_grid_mm,
    pixel_size_mm,
)


def test_pixel_centres_by_hand():
    x, y = pixel_centres_mm(4, 8.0)  # D = 2 mm
    np.testing.assert_array_equal(x, [-4.0, -2.0, 0.0, 2.0])
    np.testing.assert_array_equal(y, [2.0, 0.0, -2.0, -4.0])  # row 0 is the top
    xx, yy = pixel_grid_mm(4, 8.0)
    assert xx[3, 0] == -4.0 and yy[3, 0] == -4.0  # bottom-left pixel
    assert xx[1, 2] == 0.0 and yy[1, 2] == 0.0  # origin at (N/2 - 1, N/2)
    assert pixel_size_mm(4, 8.0) == 2.0


@pytest.mark.parametrize("bad", [0, 3, -4, 5.5])
def test_matrix_size_must_be_even(bad):
    with pytest.raises(ValueError, match="even"):
        check_matrix_size(bad)


def test_mode_mapping_matches_direct_sum():
    """finufft's f[a, b] pairs with x mode a - N/2 and y mode b - N/2 (modeord=0)."""
    rng = np.random.default_rng(7)
    n = 6
    img = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    modes = image_to_modes(img)
    np.testing.assert_array_equal(modes_to_image(modes), img)
    xx, yy = pixel_grid_mm(n, float(n))  # D = 1 mm: coordinates are the mode numbers
    wx, wy = rng.uniform(-np.pi, np.pi, size=2)
    direct = np.sum(img * np.exp(-1j * (wx * xx + wy * yy)))
    m = np.arange(n) - n // 2
    via_modes = np.sum(modes * np.exp(-1j * (wx * m[:, None] + wy * m[None, :])))
    assert via_modes == pytest.approx(direct, rel=1e-13)
