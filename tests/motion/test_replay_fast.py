"""The whole-array conversions of long recordings give scipy's numbers bit for bit.

``mrisim.motion.formats.quaternions`` redoes scipy's ``from_euler``,
``Rotation.__mul__`` and ``as_rotvec`` as numpy calls over all rows, and the
summary skips scipy's orthogonality check on matrices it built itself. The
reference here is scipy itself, row by row (the per-row path), so any
difference, even in the last bit, fails: equality, not a tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mrisim.geometry.so3 import relative_angles_deg
from mrisim.motion.formats import load_recording
from mrisim.motion.formats.quaternions import as_rotvec, compose, from_euler
from mrisim.motion.formats.recording import axes_matrix, map_axes, rotation_angles_deg
from mrisim.motion.stillness import centred_mean, speeds
from mrisim.motion.summary import SMOOTH_S, relative_poses, summarize
from mrisim.motion.trace_files import write_trace_csv


def _angles(n: int, seed: int) -> np.ndarray:
    """Euler angles (deg) from tiny to near 180, and exact zeros."""
    rng = np.random.default_rng(seed)
    scales = rng.choice([1e-6, 1e-2, 1.0, 30.0, 170.0], size=(n, 1))
    out = rng.normal(0.0, 1.0, (n, 3)) * scales
    out[:5] = 0.0
    return out


def _per_row(f, rows) -> np.ndarray:
    return np.stack([f(r) for r in rows])


@pytest.mark.parametrize("seq", ["xyz", "ZYX", "YXZ", "zxz"])
@pytest.mark.parametrize("degrees", [True, False])
def test_from_euler_is_scipys_bit_for_bit(seq, degrees):
    angles = _angles(300, 1)
    got = from_euler(seq, angles, degrees=degrees).as_quat(canonical=False)
    want = _per_row(
        lambda a: Rotation.from_euler(seq, a, degrees=degrees).as_quat(canonical=False), angles
    )
    assert np.array_equal(got, want)


def test_compose_and_as_rotvec_are_scipys_bit_for_bit():
    many = Rotation.from_euler("xyz", _angles(300, 2), degrees=True)
    one = Rotation.from_euler("xyz", [10.0, -20.0, 170.0], degrees=True)
    for p, q in ((one, many), (one.inv(), many), (many, many[::-1])):
        single = p.as_quat().ndim == 1
        want = [((p if single else p[k]) * q[k]).as_quat(canonical=False) for k in range(300)]
        assert np.array_equal(compose(p, q).as_quat(canonical=False), np.stack(want))
    # w < 0, small angles (Taylor branch), zero and near-pi rotations
    quats = np.concatenate([many.as_quat(canonical=False), -many.as_quat(canonical=False)])
    rots = Rotation.from_quat(quats)
    assert np.array_equal(as_rotvec(rots), _per_row(lambda k: rots[k].as_rotvec(), range(600)))


def test_signed_permutation_axis_map_equals_the_matrix_product(tmp_path):
    path = tmp_path / "t.csv"
    t = np.arange(40) * 0.01
    write_trace_csv(path, t, np.column_stack([np.cumsum(_angles(40, 3) * 0.1, axis=0)] * 2))
    rec = load_recording(path, device_axes=["x", "y", "z"])
    a = axes_matrix(["-y", "z", "-x"], where="test")
    rot, d = map_axes(rec, a).poses(slice(None))
    assert np.array_equal(rot, np.einsum("ij,njk,lk->nil", a, rec.rotations, a))
    assert np.array_equal(d, rec.translations_mm @ a.T)


def test_summary_of_a_recording_is_the_per_row_scipy_computation(tmp_path):
    """summarize() against the summary's formulas with scipy row by row (the per-row path)."""
    rng = np.random.default_rng(4)
    n = 400
    t = np.arange(n) * 0.01
    walk = np.cumsum(rng.normal(0.0, 0.05, (n, 6)), axis=0)
    path = tmp_path / "walk.csv"
    write_trace_csv(path, t, walk)
    rec = load_recording(path)
    params = np.loadtxt(path, delimiter=",", skiprows=1)[:, 1:]
    rows = _per_row(
        lambda p: Rotation.from_euler("xyz", p, degrees=True).as_matrix(), params[:, 3:]
    )
    assert np.array_equal(rec.rotations, rows)

    rot, d = relative_poses(rec)
    base = Rotation.from_matrix(rot[0])
    rv = _per_row(lambda r: (base.inv() * Rotation.from_matrix(r)).as_rotvec(), rot)
    width = int(round(SMOOTH_S / float(np.median(np.diff(t))))) | 1
    mean_rv = centred_mean(rv, width)
    smooth = _per_row(lambda v: (base * Rotation.from_rotvec(v)).as_matrix(), mean_rv)
    # the per-row angle of R_k^T R_k+1, with scipy's orthogonality check
    ang = np.concatenate(
        [relative_angles_deg(smooth[k : k + 1], smooth[k + 1 : k + 2]) for k in range(n - 1)]
    ) / np.diff(t)
    _, lin = speeds(t, smooth, centred_mean(d, width))
    max_rot = max(np.degrees(np.linalg.norm(Rotation.from_matrix(r).as_rotvec())) for r in rot)

    s = summarize(rec)
    assert s.max_rotation_deg == max_rot
    assert np.array_equal(
        rotation_angles_deg(rot),
        _per_row(lambda r: np.degrees(np.linalg.norm(Rotation.from_matrix(r).as_rotvec())), rot),
    )
    assert s.peak_angular_speed_deg_per_s == ang.max()
    assert s.peak_speed_mm_per_s == lin.max()
    assert np.array_equal(
        relative_angles_deg(smooth[:-1], smooth[1:], assume_valid=True) / np.diff(t), ang
    )


def test_fsl_par_window_is_converted_alone_and_equals_the_whole_file(tmp_path):
    path = tmp_path / "prefiltered_func_data_mcf.par"
    rng = np.random.default_rng(5)
    np.savetxt(path, np.column_stack([rng.normal(0, 0.01, (50, 3)), rng.normal(0, 1, (50, 3))]))
    window = load_recording(path, sample_period_s=2.0).poses(slice(10, 20))
    whole = load_recording(tmp_path / path.name, sample_period_s=2.0)
    whole = (whole.rotations[10:20], whole.translations_mm[10:20])
    assert all(np.array_equal(a, b) for a, b in zip(window, whole, strict=True))


@pytest.mark.parametrize("width", [1, 3, 7, 21])
def test_centred_mean_slices_equal_the_indexed_window_sums(width):
    """The moving average against its definition by index (the formula before slicing)."""
    rng = np.random.default_rng(6)
    for n in (1, 2, width, width + 1, 60):
        x = rng.normal(size=(n, 3))
        half = width // 2
        csum = np.concatenate([np.zeros((1, 3)), np.cumsum(x, axis=0)])
        idx = np.arange(n)
        lo, hi = np.maximum(idx - half, 0), np.minimum(idx + half + 1, n)
        want = (csum[hi] - csum[lo]) / (hi - lo)[:, None]
        assert np.array_equal(centred_mean(x, width), want)
        assert np.allclose(want[n // 2], x[lo[n // 2] : hi[n // 2]].mean(axis=0))
