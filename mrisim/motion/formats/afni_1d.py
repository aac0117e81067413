"""AFNI ``3dvolreg`` motion files: ``-1Dfile``, ``-dfile`` and ``-1Dmatrix_save``.

``-1Dfile`` rows are ``roll pitch yaw dS dL dP``: degrees about the I-S, R-L
and A-P axes, then mm toward Superior, Left and Posterior; ``-dfile`` rows add
the volume index before them and two RMS columns after (9 columns). They are
the correction ``C`` that would rotate and shift the input volume onto the
base. On AFNI's DICOM axes (x Left, y Posterior, z Superior) and about the
volume's centre ``c``::

    C(u) = R_c u + s,    R_c = Ry(yaw) Rx(pitch) Rz(roll),    s = (dL, dP, dS)

(``Rotation.from_euler("YXZ", [yaw, pitch, roll], degrees=True)``), so the
head motion is ``T(u) = R_c^T (u - s)``. This was checked against 3dvolreg's
own output: for the 150 volumes of a run of AFNI's public QC demo
(``dfile.r01.1D`` and ``mat.r01.vr.aff12.1D`` of afni/qc-demo-repo), the
saved matrices equal ``R_c^T`` to 7e-7 and their translations equal
``(I - R_c^T) c - R_c^T s`` to 6e-5 mm for one centre ``c`` (the matrices'
print precision); ``tests/motion/test_motion_formats.py`` holds one such row.

``-1Dmatrix_save`` files (12 numbers per row, the 3 x 4 matrix row by row,
"DICOM-to-DICOM") hold the base-to-input coordinate map, which is the head
motion ``T`` itself, about the DICOM origin. No time stamps: give
``sample_period_s``. ``device_axes`` defaults to ``["-x", "-y", "z"]`` (DICOM
left-posterior-superior to mrisim's right-anterior-superior).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mrisim.errors import MrisimInputError
from mrisim.motion.formats.realign import head_motion
from mrisim.motion.formats.recording import Recording
from mrisim.motion.formats.table import check_samples, numeric_rows, regular_times

__all__ = ["correction", "read"]

DEVICE_AXES = ("-x", "-y", "z")
_RIGID_TOL = 1e-3


def correction(params: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """3dvolreg's ``(R_c, s)`` from ``-1Dfile`` rows ``[roll, pitch, yaw, dS, dL, dP]``."""
    p = np.atleast_2d(params)
    rot = Rotation.from_euler("YXZ", p[:, [2, 1, 0]], degrees=True).as_matrix()
    return rot.reshape(-1, 3, 3), p[:, [4, 5, 3]].copy()


def _matrices(data: NDArray, line_nos: list[int], *, path: Path, where: str):
    m = data.reshape(-1, 3, 4)
    rot = m[:, :, :3]
    err = np.abs(np.einsum("nji,njk->nik", rot, rot) - np.eye(3)).max(axis=(1, 2))
    if np.any(err > _RIGID_TOL) or np.any(np.linalg.det(rot) < 0):
        k = int(np.argmax((err > _RIGID_TOL) | (np.linalg.det(rot) < 0)))
        raise MrisimInputError(
            f"{where}: '{path}' line {line_nos[k]}: the 3 x 3 part is not a rotation "
            "(a rigid 3dvolreg matrix is needed, not an affine with scale or shear)"
        )
    return rot.copy(), m[:, :, 3].copy()


def read(path: Path, *, sample_period_s: float | None = None, where: str = "replay") -> Recording:
    """Read a 3dvolreg ``-1Dfile`` (6 columns), ``-dfile`` (9) or ``-1Dmatrix_save`` (12) file."""
    data, line_nos = numeric_rows(path, where=where, ncols=(6, 9, 12))
    check_samples(data.shape[0], path=path, where=where)
    t = regular_times(data.shape[0], sample_period_s, fmt="afni_1d", where=where)
    if data.shape[1] == 12:
        rot, d = _matrices(data, line_nos, path=path, where=where)
    else:
        params = data[:, 1:7] if data.shape[1] == 9 else data
        rot, d = head_motion(*correction(params))
    return Recording(Path(path), "afni_1d", t, rot, d, timed=False)
