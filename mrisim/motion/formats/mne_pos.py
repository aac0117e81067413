"""MNE-Python / MaxFilter head-position files (``.pos``, ``maxfilter -headpos``).

A header line (``Time q1 q2 q3 q4 q5 q6 g-value error velocity``), then per
cHPI fit: the time (s), the vector part ``q1 q2 q3`` of a unit quaternion
with non-negative scalar part ``q0 = sqrt(1 - q1^2 - q2^2 - q3^2)``, the
translation ``q4 q5 q6`` in **metres**, and three quality columns (ignored).
Each row is the device-to-head transform ``dev_head_t`` (``mne.chpi``
starts its fits from ``rot_to_quat(info["dev_head_t"])``;
``head_pos_to_trans_rot_t`` returns ``quat_to_rot(q1..q3)`` and
``q4..q6``), so the head-to-device motion is its inverse. MNE's
``quat_to_rot`` is the textbook (Hamilton) rotation of the quaternion, which
is scipy's ``Rotation.from_quat([q1, q2, q3, q0])``.

The MEG device frame has x toward the right ear, y toward the nose and z up
(out of the top of the head): ``device_axes`` defaults to ``["x", "y", "z"]``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mrisim.errors import MrisimInputError
from mrisim.motion.formats.recording import Recording, invert
from mrisim.motion.formats.table import check_samples, check_times, numeric_rows

__all__ = ["read"]

DEVICE_AXES = ("x", "y", "z")
_MAX_TRANSLATION_M = 1.0


def read(path: Path, *, sample_period_s: float | None = None, where: str = "replay") -> Recording:
    """Read a ``.pos`` file; ``sample_period_s`` is not used (the file has times)."""
    data, line_nos = numeric_rows(path, where=where, ncols=(10,), skip_prefixes=("#", "Time"))
    check_samples(data.shape[0], path=path, where=where)
    check_times(data[:, 0], line_nos, path=path, where=where)
    vec = data[:, 1:4]
    norm2 = np.sum(vec**2, axis=1)
    if np.any(norm2 > 1.0 + 1e-6):
        k = int(np.argmax(norm2 > 1.0 + 1e-6))
        raise MrisimInputError(
            f"{where}: '{path}' line {line_nos[k]}: q1^2 + q2^2 + q3^2 = {norm2[k]:.4g} > 1; "
            "q1-q3 must be the vector part of a unit quaternion"
        )
    trans_m = data[:, 4:7]
    if np.any(np.abs(trans_m) > _MAX_TRANSLATION_M):
        k = int(np.argmax(np.any(np.abs(trans_m) > _MAX_TRANSLATION_M, axis=1)))
        raise MrisimInputError(
            f"{where}: '{path}' line {line_nos[k]}: a translation exceeds 1 m; .pos files hold "
            "metres (q4-q6), not mm"
        )
    q0 = np.sqrt(np.clip(1.0 - norm2, 0.0, None))
    rot_dh = Rotation.from_quat(np.column_stack([vec, q0])).as_matrix().reshape(-1, 3, 3)
    rot, d_m = invert(rot_dh, trans_m)
    return Recording(Path(path), "mne_pos", data[:, 0].copy(), rot, 1e3 * d_m, timed=True)
