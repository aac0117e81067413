"""XPACE / libXPACE optical-tracker logs (``xpace_NNN.log``, prospective motion correction).

Layout (from the log's own header comments)::

    # libXPACE log file
    # pose data listed are relative to the initital pose
    @x y z ( qx qy qz ) q0                       <- initial marker pose, scanner mm
    # frame time x_mm y_mm z_mm ( qx qy qz ) q0 status diff_distance diff_rotation decision
    210520 318526901 -0.0057 -0.0074 -0.0039 ( -1.7e-06 -7.3e-05 -3.6e-05 ) 1 + 0 0 *

The time is in microseconds, positions in mm, rotations unit quaternions with
the scalar part last. Each row is the marker's motion since the initial pose
in scanner coordinates; the absolute pose is that motion applied to the
initial pose, ``q_abs = q q0``, ``t_abs = rotate(t0, q) + t`` (XPaceTools'
``Motion::applyToPose``), which is ``T_abs = T_row T_0`` for head-to-scanner
transforms. Rows whose status is ``!`` (error) and lines starting with ``[``
(a non-critical error, no data) are dropped; the replay interpolates across
them. ``device_axes`` defaults to ``["x", "y", "z"]`` (the scanner frame).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mrisim.errors import MrisimInputError
from mrisim.motion.formats.recording import Recording
from mrisim.motion.formats.table import check_samples, check_times, read_text_lines

__all__ = ["MAGIC", "read", "parse_motion_line"]

DEVICE_AXES = ("x", "y", "z")
MAGIC = "# libXPACE log file"
_NUM = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
_POSE = rf"{_NUM}\s+{_NUM}\s+{_NUM}\s*\(\s*{_NUM}\s+{_NUM}\s+{_NUM}\s*\)\s*{_NUM}"
_INITIAL = re.compile(rf"^@\s*{_POSE}\s*$")
_MOTION = re.compile(rf"^(\d+)\s+(\d+)\s+{_POSE}(?:\s+(\S+))?")
_QUAT_TOL = 1e-3


def parse_motion_line(line: str) -> tuple[int, float, np.ndarray, np.ndarray, str] | None:
    """``(frame, t_s, t_mm (3,), quat_xyzw (4,), status)`` of a motion line, else None."""
    m = _MOTION.match(line.strip())
    if m is None:
        return None
    g = m.groups()
    vals = np.array([float(v) for v in g[2:9]])
    return int(g[0]), float(g[1]) * 1e-6, vals[:3], vals[3:7], g[9] or "+"


def _rotation(quat_xyzw: np.ndarray, *, path, line_no: int, where: str) -> Rotation:
    norm = float(np.linalg.norm(quat_xyzw))
    if abs(norm - 1.0) > _QUAT_TOL:
        raise MrisimInputError(
            f"{where}: '{path}' line {line_no}: the quaternion has norm {norm:.4g}; "
            "XPACE rotations are unit quaternions ( qx qy qz ) q0"
        )
    return Rotation.from_quat(quat_xyzw / norm)


def read(path: Path, *, sample_period_s: float | None = None, where: str = "replay") -> Recording:
    """Read an XPACE log: absolute marker-to-scanner poses (mm) at the logged times."""
    initial = None
    frames: list[tuple[int, float, np.ndarray, np.ndarray]] = []
    for line_no, line in enumerate(read_text_lines(path, where=where), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith(("#", "[")):
            continue
        if stripped.startswith("@"):
            m = _INITIAL.match(stripped)
            if m is None:
                raise MrisimInputError(
                    f"{where}: '{path}' line {line_no}: the initial pose must read "
                    "'@x y z ( qx qy qz ) q0'"
                )
            v = np.array([float(x) for x in m.groups()])
            initial = (v[:3], _rotation(v[3:7], path=path, line_no=line_no, where=where))
            continue
        parsed = parse_motion_line(stripped)
        if parsed is None:
            raise MrisimInputError(
                f"{where}: '{path}' line {line_no}: not an XPACE motion line "
                "'frame time x y z ( qx qy qz ) q0 status ...'"
            )
        _, t_s, d, q, status = parsed
        if status == "!":
            continue
        frames.append((line_no, t_s, d, q))
    if initial is None:
        raise MrisimInputError(f"{where}: '{path}' has no initial pose line '@x y z ( q ) q0'")
    check_samples(len(frames), path=path, where=where)
    line_nos = [f[0] for f in frames]
    t = np.array([f[1] for f in frames])
    check_times(t, line_nos, path=path, where=where)
    rel = Rotation.concatenate(
        [_rotation(f[3], path=path, line_no=f[0], where=where) for f in frames]
    )
    d_rel = np.array([f[2] for f in frames])
    t0, r0 = initial
    rot = (rel * r0).as_matrix().reshape(-1, 3, 3)
    d = rel.apply(t0).reshape(-1, 3) + d_rel
    return Recording(Path(path), "xpace_log", t, rot, d, timed=True)
