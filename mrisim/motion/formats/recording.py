"""A recorded head-motion trajectory: time stamps and rigid transforms, in mrisim's frame.

Every reader in :mod:`mrisim.motion.formats` returns a :class:`Recording`: the
transform that maps the head frame to the device frame at each sample
(``p_device = R p_head + d``), already converted from the file's own units,
rotation convention and direction, but still on the **device's** axes. The
device axes are mapped to mrisim's scanner axes by :func:`map_axes` (a signed
permutation, given per format in :data:`mrisim.motion.formats.registry.FORMATS`
and overridable with a replay's ``device_axes``).

Poses are then taken relative to a reference sample ``t0``
(``docs/conventions.md``, "Tracker frame and calibration")::

    R_rel = R(t) R(t0)^T,        d_rel = d(t) - R_rel d(t0),

which is :func:`relative_to`: the motion of the head since ``t0``, in the
device frame.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mrisim.errors import MrisimInputError
from mrisim.motion.formats.quaternions import as_rotvec

__all__ = [
    "Recording",
    "PoseRows",
    "AXIS_PATTERN",
    "axes_matrix",
    "map_axes",
    "relative_to",
    "invert",
    "as_rotations",
]

#: One entry of a ``device_axes`` list: an optional sign and a device axis.
AXIS_PATTERN = r"^[+-]?[xyz]$"


#: ``rows(index)``: the rotations (k, 3, 3) and translations (k, 3) of the rows ``index``.
PoseRows = Callable[[slice | NDArray[np.intp]], tuple[NDArray[np.float64], NDArray[np.float64]]]


class Recording:
    """Samples of a rigid head trajectory as a file holds them (head -> device).

    Either the transforms themselves (``rotations``, ``translations_mm``) or
    ``rows``, a function converting the file's values of any rows into
    transforms: a replay converts only the rows it plays (:meth:`poses`), a
    summary all of them (the properties, converted once).

    Attributes
    ----------
    path : Path
        The file.
    format : str
        Its format name (a key of ``FORMATS``).
    t_s : ndarray, shape (n,)
        Strictly increasing sample times (s), from the file or from
        ``sample_period_s``.
    rotations : ndarray, shape (n, 3, 3)
        Head-to-device rotations.
    translations_mm : ndarray, shape (n, 3)
        Head-to-device translations (mm).
    timed : bool
        Whether the times come from the file (False: ``i * sample_period_s``).
    """

    def __init__(
        self,
        path: Path,
        format: str,
        t_s: NDArray[np.float64],
        rotations: NDArray[np.float64] | None = None,
        translations_mm: NDArray[np.float64] | None = None,
        timed: bool = True,
        *,
        rows: PoseRows | None = None,
    ) -> None:
        if (rows is None) == (rotations is None or translations_mm is None):
            raise ValueError("a Recording takes rotations and translations_mm, or rows")
        self.path = Path(path)
        self.format = format
        self.t_s = t_s
        self.timed = timed
        self._rows = rows
        self._full = None if rows is not None else (rotations, translations_mm)

    def _all(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if self._full is None:
            rot, d = self._rows(slice(None))
            for a in (rot, d):
                a.setflags(write=False)
            self._full = (rot, d)
        return self._full

    @property
    def rotations(self) -> NDArray[np.float64]:
        """Head-to-device rotations, shape (n, 3, 3)."""
        return self._all()[0]

    @property
    def translations_mm(self) -> NDArray[np.float64]:
        """Head-to-device translations (mm), shape (n, 3)."""
        return self._all()[1]

    def poses(
        self, index: slice | NDArray[np.intp]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The rotations and translations of the rows ``index`` (only those converted)."""
        if self._full is not None:
            return self._full[0][index], self._full[1][index]
        return self._rows(index)

    def with_rows(self, rows: PoseRows) -> Recording:
        """The same samples with their transforms given by ``rows``."""
        return Recording(self.path, self.format, self.t_s, timed=self.timed, rows=rows)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.t_s.size)


def invert(
    rotations: NDArray[np.float64], translations: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The inverse transforms: ``(R^T, -R^T d)`` for each ``(R, d)``."""
    rot_t = np.transpose(rotations, (0, 2, 1))
    return rot_t, -np.einsum("nij,nj->ni", rot_t, translations)


def axes_matrix(device_axes: tuple[str, str, str] | list[str], *, where: str) -> NDArray:
    """The signed permutation ``A`` with ``v_mrisim = A v_device``.

    ``device_axes[i]`` names the device axis (with an optional sign) that
    becomes mrisim's axis ``i`` (x, y, z): ``["-x", "-y", "z"]`` turns a
    left-posterior-superior device frame into a right-anterior-superior one.
    """
    if len(device_axes) != 3 or not all(re.match(AXIS_PATTERN, a) for a in device_axes):
        raise MrisimInputError(
            f"{where}: device_axes must be three of x, y, z with optional signs, e.g. "
            f"['-x', '-y', 'z']; got {list(device_axes)}"
        )
    letters = [a.lstrip("+-") for a in device_axes]
    if sorted(letters) != ["x", "y", "z"]:
        raise MrisimInputError(
            f"{where}: device_axes must name each of x, y, z once; got {list(device_axes)}"
        )
    out = np.zeros((3, 3))
    for i, axis in enumerate(device_axes):
        out[i, "xyz".index(axis.lstrip("+-"))] = -1.0 if axis.startswith("-") else 1.0
    return out


def as_rotations(rotations: NDArray[np.float64]) -> Rotation:
    """The rotation matrices of a :class:`Recording` (or products of them) as a ``Rotation``.

    Every reader builds its matrices with scipy's ``as_matrix`` (a matrix map
    is orthogonalised by ``from_matrix`` first), and they are only composed
    afterwards, so they are rotations to rounding: scipy's validity check
    (``assume_valid=False``, which would orthogonalise a matrix that is not)
    is skipped, which gives the same quaternions at a fraction of the cost.
    """
    return Rotation.from_matrix(rotations, assume_valid=True)


def _signed_permutation(a: NDArray) -> tuple[NDArray[np.intp], NDArray] | None:
    """``(perm, sign)`` with ``a[i, perm[i]] = sign[i]``, zeros elsewhere; None if not so."""
    perm = np.argmax(np.abs(a), axis=1)
    sign = a[np.arange(3), perm]
    rebuilt = np.zeros((3, 3))
    rebuilt[np.arange(3), perm] = sign
    if not (np.array_equal(rebuilt, a) and np.all(np.abs(sign) == 1.0)):
        return None
    return perm, sign


def map_axes(recording: Recording, device_axes: NDArray) -> Recording:
    """The recording with its transforms expressed on mrisim's axes.

    With ``A`` from :func:`axes_matrix`, a transform ``(R, d)`` on the device
    axes becomes ``(A R A^T, A d)``. ``A`` may be a reflection (FSL's
    left-handed scaled-mm axes); ``A R A^T`` is a rotation either way.
    """
    a = np.asarray(device_axes, dtype=np.float64)
    signed = _signed_permutation(a)

    def rows(index: slice | NDArray[np.intp]) -> tuple[NDArray, NDArray]:
        rot, d = recording.poses(index)
        if signed is None:
            return np.einsum("ij,njk,lk->nil", a, rot, a), d @ a.T
        # (A R A^T)[i, l] = s_i s_l R[p_i, p_l] and (A d)_i = s_i d[p_i], without the sums of
        # zero products (the same values; only the sign of a zero may differ).
        perm, sign = signed
        if np.array_equal(perm, np.arange(3)) and np.all(sign == 1.0):
            return rot, d  # the identity map
        out_rot = rot[:, perm][:, :, perm] * (sign[:, None] * sign[None, :])
        return np.ascontiguousarray(out_rot), np.ascontiguousarray(d[:, perm] * sign)

    return recording.with_rows(rows)


def relative_to(
    rotations: NDArray[np.float64],
    translations_mm: NDArray[np.float64],
    rot0: NDArray[np.float64],
    d0_mm: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``R_rel = R R0^T`` and ``d_rel = d - R_rel d0``: the motion since the pose ``(R0, d0)``."""
    rel = np.einsum("nij,kj->nik", rotations, rot0)
    return rel, translations_mm - rel @ d0_mm


def rotation_angles_deg(rotations: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation angle of each matrix (deg), from the rotation vector's norm."""
    return np.degrees(np.linalg.norm(as_rotvec(as_rotations(rotations)), axis=-1))
