"""FSL MCFLIRT ``.par`` files (``mcflirt -plots``).

Six columns per volume: ``rx ry rz`` (rad) then ``tx ty tz`` (mm), no time
stamps (give ``sample_period_s``, the TR). Each row is FSL's
``decompose_aff`` of the volume-to-reference matrix ``MAT_i``, written with
FSL's ``construct_rotmat_euler`` (miscmaths): ``R = Rx.Ry.Rz`` of FSL's
elementary matrices, whose sines carry the opposite sign to the textbook
ones, so that (``rotmat2euler``: ``sy = -R(1,3)``, ``sz = R(1,2)/cy``,
``sx = R(2,3)/cy``)::

    R_c = [[ cy cz,             cy sz,             -sy   ],
           [ sx sy cz - cx sz,  sx sy sz + cx cz,  sx cy ],
           [ cx sy cz + sx sz,  cx sy sz - sx cz,  cx cy ]]

which is ``Rotation.from_euler("xyz", [rx, ry, rz]).inv()``. The rotation is
about the volume's centre, the translation added after it; mrisim takes the
centre as its origin, so ``C(u) = R_c u + t``. The head motion is ``C^-1``
(:mod:`mrisim.motion.formats.realign`).

FSL's scaled-mm axes are radiological: x points to the subject's **left**,
y anterior, z superior (x is flipped for neurological images), so the default
``device_axes`` is ``["-x", "y", "z"]`` (for an axial acquisition whose voxel
axes run along left-right, anterior-posterior, inferior-superior).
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

DEVICE_AXES = ("-x", "y", "z")


def correction(params: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """MCFLIRT's volume-to-reference ``(R_c, t_c)`` from rows ``[rx, ry, rz, tx, ty, tz]``."""
    p = np.atleast_2d(params)
    rot = Rotation.from_euler("xyz", p[:, :3]).inv().as_matrix().reshape(-1, 3, 3)
    return rot, p[:, 3:6].copy()


def read(path: Path, *, sample_period_s: float | None = None, where: str = "replay") -> Recording:
    """Read a ``.par`` file; the head-to-device motion of each volume, on FSL's axes."""
    data, _ = numeric_rows(path, where=where, ncols=(6,))
    check_samples(data.shape[0], path=path, where=where)
    check_radians(data[:, :3], path=path, where=where, fmt="fsl_par")
    t = regular_times(data.shape[0], sample_period_s, fmt="fsl_par", where=where)

    def rows(index: slice | NDArray[np.intp]) -> tuple[NDArray, NDArray]:
        return head_motion(*correction(data[index]))  # row by row: a replay converts its window

    return Recording(Path(path), "fsl_par", t, timed=False, rows=rows)
