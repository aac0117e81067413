"""Slice profiles: each transform against a brute-force integral of its weight."""

from __future__ import annotations

import numpy as np
import pytest

from mrisim.phantom.slice_profile import SliceProfile


@pytest.mark.parametrize("kind", ["rectangular", "gaussian", "windowed_sinc"])
def test_transform_is_the_integral_of_the_weight(kind):
    profile = SliceProfile(kind=kind, thickness_mm=4.0, time_bandwidth=6.0)
    w = np.arange(-40.0, 40.0, 0.004) + 0.002  # midpoints; the windowed sinc's tails are long
    f = np.array([0.0, 0.05, 0.13, 0.31])
    ref = (profile.weight(w)[None, :] * np.cos(2 * np.pi * np.outer(f, w))).sum(axis=1) * 0.004
    tol = 2e-4 if kind == "windowed_sinc" else 1e-6
    np.testing.assert_allclose(profile.transform(f), ref, rtol=0, atol=tol * 4.0)


def test_fwhm_is_the_thickness():
    rect = SliceProfile(kind="rectangular", thickness_mm=5.0)
    np.testing.assert_array_equal(rect.weight(np.array([-2.51, -2.49, 2.49, 2.51])), [0, 1, 1, 0])
    for kind in ("gaussian", "windowed_sinc"):
        profile = SliceProfile(kind=kind, thickness_mm=5.0, time_bandwidth=8.0)
        peak = float(profile.weight(np.array([0.0]))[0])
        edge = float(profile.weight(np.array([2.5]))[0])
        assert abs(edge / peak - 0.5) < 0.03, kind
    assert SliceProfile(kind="rectangular", thickness_mm=5.0).integral_mm == 5.0


def test_bad_profiles_are_refused():
    with pytest.raises(ValueError, match="unknown slice profile"):
        SliceProfile(kind="boxcar")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="thickness_mm"):
        SliceProfile(thickness_mm=0.0)
