"""MRD geometry of the ISMRMRD writer, read back with the ismrmrd package.

A tilted slab worked out by hand, and a property over random poses: the
file's ``position`` and directions (LPS) map back to the FOV frame
``(R_hat, d_hat)`` and the slab position ``z0`` the writer was given.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from mrd_reader import FLIP_XY, read_mrd

from mrisim.export.ismrmrd import MrdEncoding, write_ismrmrd

N, FOV_MM = 8, 200.0


def write_one_spoke(path: Path, rotation, translation_mm, z0_mm: float) -> None:
    """One spoke of an N = 8 single-coil file, the FOV frame (rotation, translation_mm)."""
    n_read = 2 * N
    kr = (np.arange(n_read) - n_read / 2) / (2 * FOV_MM)
    encoding = MrdEncoding(
        run_name="geometry", n=N, fov_mm=FOV_MM, oversampling=2, tr_ms=5.0,
        ordering="golden", slab_position_mm=z0_mm, slab_thickness_mm=5.0,
    )  # fmt: skip
    write_ismrmrd(
        path,
        encoding,
        label="case",
        kspace=np.ones((1, n_read), complex),
        kx=kr[None],
        ky=np.zeros((1, n_read)),
        spoke_times_s=[0.0],
        fov_rotation=np.asarray(rotation)[None],
        fov_translation_mm=np.asarray(translation_mm)[None],
    )


def test_hand_computed_tilted_slab(tmp_path):
    """R_hat = Rx(90 deg) (a nod that stands the slab up), d_hat = (5, 0, -2) mm, z0 = 10 mm.

    R_hat's columns in the scanner frame (x right, y anterior, z superior):
    x -> (1, 0, 0), y -> (0, 0, 1), z -> (0, -1, 0). The slab centre is
    d_hat + z0 R_hat z = (5, 0, -2) + 10 (0, -1, 0) = (5, -10, -2) mm, 10 mm
    posterior of the shift. In LPS (-x, -y, z): position (-5, 10, -2),
    read_dir (-1, 0, 0), phase_dir (0, 0, 1), slice_dir (0, 1, 0): a coronal
    slab whose normal points posterior, read_dir x phase_dir = slice_dir.
    """
    rx90 = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]
    write_one_spoke(tmp_path / "case.h5", rx90, [5.0, 0.0, -2.0], 10.0)
    acq = read_mrd(tmp_path / "case.h5").spokes[0]
    np.testing.assert_allclose(acq.position, [-5.0, 10.0, -2.0], atol=1e-6)
    np.testing.assert_allclose(acq.read_dir, [-1.0, 0.0, 0.0], atol=1e-7)
    np.testing.assert_allclose(acq.phase_dir, [0.0, 0.0, 1.0], atol=1e-7)
    np.testing.assert_allclose(acq.slice_dir, [0.0, 1.0, 0.0], atol=1e-7)


def rotation_from_quaternion(q) -> np.ndarray:
    w, x, y, z = np.asarray(q) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


unit = st.floats(-1.0, 1.0, allow_nan=False)
quaternions = st.tuples(unit, unit, unit, unit).filter(lambda q: np.linalg.norm(q) > 0.1)
mm = st.floats(-80.0, 80.0, allow_nan=False)


@settings(max_examples=25, deadline=None)
@given(q=quaternions, d=st.tuples(mm, mm, mm), z0=st.floats(-60.0, 60.0, allow_nan=False))
def test_file_geometry_maps_back_to_the_pose_and_slab(q, d, z0):
    rotation = rotation_from_quaternion(q)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "pose.h5"
        write_one_spoke(path, rotation, d, z0)
        mrd = read_mrd(path)
    acq = mrd.spokes[0]
    z0_file = mrd.user_double("slab_position_mm")
    lps = np.column_stack([acq.read_dir, acq.phase_dir, acq.slice_dir]).astype(float)
    r_back = FLIP_XY @ lps  # LPS -> scanner frame (its own inverse)
    d_back = FLIP_XY @ np.asarray(acq.position, float) - z0_file * r_back[:, 2]
    np.testing.assert_allclose(r_back, rotation, atol=1e-6)
    np.testing.assert_allclose(d_back, d, atol=2e-5)
    assert z0_file == z0
    # a right-handed frame, in LPS as in the scanner frame
    np.testing.assert_allclose(np.cross(acq.read_dir, acq.phase_dir), acq.slice_dir, atol=1e-6)
