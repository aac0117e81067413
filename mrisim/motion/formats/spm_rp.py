"""SPM Realign ``rp_*.txt`` files.

Six columns per volume: ``x y z`` (mm) then ``pitch roll yaw`` (rad), no time
stamps (give ``sample_period_s``). A row is ``spm_imatrix(V(i).mat /
V(1).mat)``, the rigid part of ``spm_matrix``: ``A = T R1 R2 R3`` with (from
``spm_matrix.m``)::

    R1 = [[1, 0, 0], [0, cos p, sin p], [0, -sin p, cos p]]
    R2 = [[cos r, 0, sin r], [0, 1, 0], [-sin r, 0, cos r]]
    R3 = [[cos y, sin y, 0], [-sin y, cos y, 0], [0, 0, 1]]

that is ``R_c = Rx(-p) Ry(r) Rz(-y)`` in textbook terms,
``Rotation.from_euler("XYZ", [-p, r, -y])``, and ``C(x) = R_c x + t``.
``V(i).mat / V(1).mat`` maps where the reference image puts an anatomical
point to where volume i has it back, so it is the correction and the head
motion is ``C^-1``. SPM's world axes are right, anterior, superior (NIfTI
RAS+): ``device_axes`` defaults to ``["x", "y", "z"]``. The rotation is about
the world origin, which mrisim takes as its own.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mrisim.motion.formats.realign import check_radians, head_motion
from mrisim.motion.formats.recording import Recording
from mrisim.motion.formats.table import check_samples, numeric_rows, regular_times

__all__ = ["correction", "read"]

DEVICE_AXES = ("x", "y", "z")


def correction(params: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """SPM's ``(R_c, t_c)`` from rows ``[x, y, z, pitch, roll, yaw]``."""
    p = np.atleast_2d(params)
    angles = np.column_stack([-p[:, 3], p[:, 4], -p[:, 5]])
    return Rotation.from_euler("XYZ", angles).as_matrix().reshape(-1, 3, 3), p[:, :3].copy()


def read(path: Path, *, sample_period_s: float | None = None, where: str = "replay") -> Recording:
    """Read an ``rp_*.txt`` file; the head-to-device motion of each volume."""
    data, _ = numeric_rows(path, where=where, ncols=(6,))
    check_samples(data.shape[0], path=path, where=where)
    check_radians(data[:, 3:], path=path, where=where, fmt="spm_rp")
    t = regular_times(data.shape[0], sample_period_s, fmt="spm_rp", where=where)
    rot, d = head_motion(*correction(data))
    return Recording(Path(path), "spm_rp", t, rot, d, timed=False)
