"""What the fMRI realignment formats share: the file holds the *correction*.

FSL MCFLIRT, SPM Realign and AFNI 3dvolreg all write, for volume i, the rigid
transform ``C_i`` that carries volume i's coordinates back onto the reference
volume (MCFLIRT's ``MAT_i`` maps the input volume to the reference, SPM's
``rp`` row is ``spm_imatrix(V(i).mat / V(1).mat)``, AFNI's ``-1Dfile`` row is
the rotation and shift that would align the input with the base). The head
motion since the reference is the inverse, ``T_i = C_i^-1`` (:func:`head_motion`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mrisim.errors import MrisimInputError
from mrisim.motion.formats.recording import invert

__all__ = ["head_motion", "check_radians"]

#: Largest rotation (rad) a realignment file may hold before its unit is suspect.
MAX_RADIANS = math.pi / 4


def head_motion(
    correction_rot: NDArray[np.float64], correction_t_mm: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Head-to-device motion ``T = C^-1`` from the corrections ``C = (R_c, t_c)``."""
    return invert(correction_rot, correction_t_mm)


def check_radians(
    angles: NDArray[np.float64], *, path, where: str, fmt: str, limit_rad: float = MAX_RADIANS
) -> None:
    """One line if a rotation column is too large to be radians (a file in degrees).

    ``limit_rad`` is the largest plausible value: :data:`MAX_RADIANS` for a
    realignment (head motion between volumes), pi for a table of absolute
    poses (angles in radians are wrapped to [-pi, pi] by every tracker's software).
    """
    peak = float(np.max(np.abs(angles))) if angles.size else 0.0
    if peak > limit_rad:
        raise MrisimInputError(
            f"{where}: '{path}' is read as {fmt}, whose rotations are radians, but one is "
            f"{peak:.3g} rad ({math.degrees(peak):.0f} deg); the file looks like degrees "
            "or another format (give format: explicitly)"
        )
