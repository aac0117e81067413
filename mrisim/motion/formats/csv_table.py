"""A generic CSV or TSV recording with a declared column map (format ``csv``).

Without a ``columns:`` map this is mrisim's own trace file: a header naming
``t_s, tx_mm, ty_mm, tz_mm, rx_deg, ry_deg, rz_deg`` (other columns ignored),
Euler angles in degrees, extrinsic x then y then z (``R = Rz Ry Rx``), the
head-to-device pose relative to the reference pose. A ``columns:`` map
(:class:`CsvColumns`) names the time column and its unit (or none, with
``sample_period_s``), the three translation columns and their unit, and the
rotation: Euler angles with their axis order, extrinsic or intrinsic, and
unit; a quaternion (``wxyz`` or ``xyzw``); a rotation vector; or a 3 x 3
matrix row by row; and whether the file holds head-to-device transforms or
their inverse.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, model_validator
from scipy.spatial.transform import Rotation

from mrisim.config import StrictModel
from mrisim.errors import MrisimInputError
from mrisim.motion.formats import quaternions
from mrisim.motion.formats.realign import check_radians
from mrisim.motion.formats.recording import Recording, invert
from mrisim.motion.formats.table import (
    check_samples,
    check_times,
    named_columns,
    regular_times,
)

__all__ = ["CsvColumns", "read"]

DEVICE_AXES = ("x", "y", "z")
_TIME_SCALE = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
_LENGTH_SCALE = {"mm": 1.0, "cm": 10.0, "m": 1e3}
_N_ROTATION = {"euler": 3, "rotvec": 3, "quaternion": 4, "matrix": 9}
_DELIMITERS = {"auto": None, "comma": ",", "tab": "\t", "semicolon": ";"}


class CsvColumns(StrictModel):
    """The column map of a generic CSV/TSV recording (the replay's ``columns:`` key)."""

    time: str | None = Field("t_s", description="time column; None: use sample_period_s")
    time_unit: Literal["s", "ms", "us"] = "s"
    translation: tuple[str, str, str] = ("tx_mm", "ty_mm", "tz_mm")
    translation_unit: Literal["mm", "cm", "m"] = "mm"
    rotation: Literal["euler", "quaternion", "rotvec", "matrix"] = "euler"
    rotation_columns: list[str] = Field(
        default_factory=lambda: ["rx_deg", "ry_deg", "rz_deg"],
        description="3 (euler, rotvec), 4 (quaternion) or 9 (matrix, row by row) columns",
    )
    angle_unit: Literal["deg", "rad"] = Field("deg", description="for euler and rotvec")
    euler_order: str = Field("xyz", pattern=r"^[xyz]{3}$", description="axes in the file's order")
    euler_frame: Literal["extrinsic", "intrinsic"] = "extrinsic"
    quaternion_order: Literal["wxyz", "xyzw"] = "wxyz"
    transform: Literal["head_to_device", "device_to_head"] = "head_to_device"
    delimiter: Literal["auto", "comma", "tab", "semicolon"] = "auto"

    @model_validator(mode="after")
    def _rotation_column_count(self):
        want = _N_ROTATION[self.rotation]
        if len(self.rotation_columns) != want:
            raise ValueError(
                f"rotation_columns: a {self.rotation} needs {want} columns, "
                f"got {len(self.rotation_columns)}"
            )
        return self


def _rotations(values: np.ndarray, cols: CsvColumns) -> Rotation:
    if cols.rotation == "euler":
        seq = cols.euler_order if cols.euler_frame == "extrinsic" else cols.euler_order.upper()
        return quaternions.from_euler(seq, values, degrees=cols.angle_unit == "deg")
    if cols.rotation == "rotvec":
        return Rotation.from_rotvec(values, degrees=cols.angle_unit == "deg")
    if cols.rotation == "quaternion":
        xyzw = values if cols.quaternion_order == "xyzw" else values[:, [1, 2, 3, 0]]
        return Rotation.from_quat(xyzw)
    return Rotation.from_matrix(values.reshape(-1, 3, 3))


def read(
    path: Path,
    *,
    sample_period_s: float | None = None,
    columns: CsvColumns | None = None,
    where: str = "replay",
) -> Recording:
    """Read a CSV/TSV recording with the column map ``columns`` (mrisim's own by default)."""
    cols = CsvColumns() if columns is None else columns
    names = [*cols.translation, *cols.rotation_columns]
    if cols.time is not None:
        names = [cols.time, *names]
    data, line_nos = named_columns(path, names, delimiter=_DELIMITERS[cols.delimiter], where=where)
    check_samples(data.shape[0], path=path, where=where)
    if cols.time is not None:
        t = data[:, 0] * _TIME_SCALE[cols.time_unit]
        check_times(t, line_nos, path=path, where=where)
        data = data[:, 1:]
    else:
        t = regular_times(data.shape[0], sample_period_s, fmt="csv (no time column)", where=where)
    d = data[:, :3] * _LENGTH_SCALE[cols.translation_unit]
    rot_values = data[:, 3:]
    if cols.rotation in ("euler", "rotvec") and cols.angle_unit == "rad":
        check_radians(
            rot_values, path=path, where=where, fmt="csv with angle_unit: rad", limit_rad=math.pi
        )
    if cols.rotation == "quaternion":
        norm = np.linalg.norm(rot_values, axis=1)
        if np.any(np.abs(norm - 1.0) > 1e-3):
            k = int(np.argmax(np.abs(norm - 1.0) > 1e-3))
            raise MrisimInputError(
                f"{where}: '{path}' line {line_nos[k]}: the quaternion has norm {norm[k]:.4g}; "
                "expected a unit quaternion"
            )
    if cols.rotation == "matrix":
        m = rot_values.reshape(-1, 3, 3)
        err = np.abs(np.einsum("nji,njk->nik", m, m) - np.eye(3)).max(axis=(1, 2))
        if np.any(err > 1e-3) or np.any(np.linalg.det(m) < 0):
            k = int(np.argmax((err > 1e-3) | (np.linalg.det(m) < 0)))
            raise MrisimInputError(
                f"{where}: '{path}' line {line_nos[k]}: the 3 x 3 matrix is not a rotation"
            )

    def rows(index: slice | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rot = _rotations(rot_values[index], cols).as_matrix().reshape(-1, 3, 3)
        if cols.transform == "device_to_head":
            return invert(rot, d[index])
        return rot, d[index]

    return Recording(Path(path), "csv", t, timed=cols.time is not None, rows=rows)
