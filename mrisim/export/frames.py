"""The one map from mrisim's scanner frame to the patient frames of the exports.

mrisim's scanner frame (``docs/conventions.md``, "Frames and units") has its
origin at the isocentre and its axes along the patient's **right** (x),
**anterior** (y) and **superior** (z) for a head-first supine patient
(:data:`PATIENT_POSITION`): it is the patient RAS frame itself. The exports
use the two patient frames their formats require:

- **LPS** (left, posterior, superior), the frame of the MRD (ISMRMRD) spec's
  ``position`` and ``read_dir``/``phase_dir``/``slice_dir``:
  ``p_LPS = SCANNER_TO_LPS @ p = (-x, -y, z)`` (:data:`SCANNER_TO_LPS`);
- **RAS**, NIfTI's world frame: ``p_RAS = p`` (:data:`SCANNER_TO_RAS`).

Both are proper rotations' images of the same right-handed frame (the map
flips two axes), so a right-handed set of directions stays right-handed.

The FOV frame of a spoke is the transform ``u -> R_fov u + d_fov`` the
scanner applied for it (``SpokePhysics.fov_frame``: the full estimated pose
with slice physics, its in-plane part with planar physics); the slab is
centred at ``u = (0, 0, z0)``, so its centre lies at ``d_fov + z0 R_fov z``
(:func:`slab_centre_mm`) and the readout, phase and slice axes are the columns
of ``R_fov`` (:func:`mrd_geometry`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PATIENT_POSITION",
    "SCANNER_TO_LPS",
    "SCANNER_TO_RAS",
    "MrdGeometry",
    "mrd_geometry",
    "slab_centre_mm",
]

#: The patient position the frame map assumes (MRD ``measurementInformation.patientPosition``).
PATIENT_POSITION = "HFS"

#: Scanner frame (x right, y anterior, z superior) to LPS: flip x and y.
SCANNER_TO_LPS = np.diag([-1.0, -1.0, 1.0])
SCANNER_TO_LPS.setflags(write=False)

#: Scanner frame to NIfTI's RAS: the identity (the scanner frame is RAS).
SCANNER_TO_RAS = np.eye(3)
SCANNER_TO_RAS.setflags(write=False)


@dataclass(frozen=True)
class MrdGeometry:
    """Per spoke, the MRD geometry fields in LPS: ``position`` (mm) and the three directions.

    Each attribute has shape (n_spokes, 3).
    """

    position_mm: NDArray[np.float64]
    read_dir: NDArray[np.float64]
    phase_dir: NDArray[np.float64]
    slice_dir: NDArray[np.float64]


def slab_centre_mm(
    rotation_fov: ArrayLike, translation_fov_mm: ArrayLike, slab_position_mm: float
) -> NDArray[np.float64]:
    """``d_fov + z0 R_fov z``: the centre of the excited slab in the scanner frame (mm).

    Parameters
    ----------
    rotation_fov : array_like, shape (n, 3, 3)
        The FOV frames' rotations.
    translation_fov_mm : array_like, shape (n, 3)
        Their translations (mm).
    slab_position_mm : float
        ``z0``, the slab centre along the FOV frame's z (0 for a planar 2D object).
    """
    r = np.asarray(rotation_fov, dtype=np.float64).reshape(-1, 3, 3)
    d = np.asarray(translation_fov_mm, dtype=np.float64).reshape(-1, 3)
    return d + float(slab_position_mm) * r[:, :, 2]


def mrd_geometry(
    rotation_fov: ArrayLike, translation_fov_mm: ArrayLike, slab_position_mm: float
) -> MrdGeometry:
    """The MRD ``position``, ``read_dir``, ``phase_dir``, ``slice_dir`` of each FOV frame, in LPS.

    ``position = L (d_fov + z0 R_fov z)``, ``read_dir = L R_fov x``,
    ``phase_dir = L R_fov y``, ``slice_dir = L R_fov z`` with
    ``L`` = :data:`SCANNER_TO_LPS`; ``slice_dir = read_dir x phase_dir``.
    """
    r = np.asarray(rotation_fov, dtype=np.float64).reshape(-1, 3, 3)
    lps = np.einsum("ij,sjk->sik", SCANNER_TO_LPS, r)
    centre = slab_centre_mm(r, translation_fov_mm, slab_position_mm)
    return MrdGeometry(
        position_mm=centre @ SCANNER_TO_LPS.T,
        read_dir=lps[:, :, 0],
        phase_dir=lps[:, :, 1],
        slice_dir=lps[:, :, 2],
    )
