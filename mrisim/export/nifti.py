"""NIfTI images of a run: ``magnitude.nii.gz`` (float32) and ``complex.nii.gz`` (complex64).

The image ``img[i, j] = img[y, x]`` of mrisim's grid (``mrisim/geometry/grid.py``:
pixel ``(i, j)`` at ``x = (j - N/2) D``, ``y = (N/2 - 1 - i) D``) is stored
as the NIfTI array ``data[u, v, 0] = img[N - 1 - v, u]`` (``u`` along x,
``v`` along y, i.e. :func:`mrisim.geometry.grid.image_to_modes`), with the affine::

    [[D, 0, 0, -N/2 D],
     [0, D, 0, -N/2 D],
     [0, 0, T, z0    ],
     [0, 0, 0, 1     ]]

so that voxel ``(u, v, 0)`` is centred at mrisim's ``(x, y, z0)`` in mm, and
the voxel is ``T`` thick: the slab's thickness and centre with slice physics
(``T = D``, ``z0 = 0`` for a planar 2D object, which has no slab). World
coordinates are NIfTI's RAS, which is mrisim's scanner frame itself
(:mod:`mrisim.export.frames`; ``qform_code = sform_code = 1``, scanner
anatomical), so ``nibabel.aff2axcodes`` reads ``('R', 'A', 'S')``: the
ISMRMRD export's ``read_dir``, ``phase_dir`` and ``slice_dir`` of the
reference FOV. Every image, the gold standard's and each estimator's, is of
the head in that reference FOV, the frame prospective correction keeps it in.
"""

from __future__ import annotations

from pathlib import Path

import nibabel as nib
import numpy as np
from numpy.typing import NDArray

from mrisim.export.frames import SCANNER_TO_RAS
from mrisim.geometry.grid import image_to_modes, pixel_size_mm

__all__ = ["COMPLEX_FILE", "MAGNITUDE_FILE", "affine", "write_nifti"]

#: The two files of an image's folder.
MAGNITUDE_FILE = "magnitude.nii.gz"
COMPLEX_FILE = "complex.nii.gz"


def affine(
    n: int, fov_mm: float, *, slab_thickness_mm: float | None = None, slab_position_mm: float = 0.0
) -> NDArray[np.float64]:
    """The voxel-to-RAS affine of an N x N image (see the module docstring)."""
    d = pixel_size_mm(n, fov_mm)
    t = d if slab_thickness_mm is None else float(slab_thickness_mm)
    scanner = np.diag([d, d, t, 1.0])
    scanner[:3, 3] = (-n / 2 * d, -n / 2 * d, float(slab_position_mm))
    out = np.eye(4)
    out[:3] = SCANNER_TO_RAS @ scanner[:3]
    return out


def write_nifti(
    folder: Path,
    image: NDArray[np.complex128],
    *,
    fov_mm: float,
    slab_thickness_mm: float | None = None,
    slab_position_mm: float = 0.0,
    description: str = "",
) -> None:
    """Write :data:`MAGNITUDE_FILE` and :data:`COMPLEX_FILE` of ``image`` into ``folder`` (made)."""
    n = image.shape[0]
    aff = affine(n, fov_mm, slab_thickness_mm=slab_thickness_mm, slab_position_mm=slab_position_mm)
    data = image_to_modes(image)[:, :, None]
    folder = Path(folder)
    folder.mkdir(parents=True)
    for name, values in ((MAGNITUDE_FILE, np.abs(data).astype(np.float32)),
                         (COMPLEX_FILE, data.astype(np.complex64))):  # fmt: skip
        img = nib.Nifti1Image(values, aff)
        img.header.set_xyzt_units("mm", "sec")
        img.header["descrip"] = description.encode("ascii", "replace")[:79]
        img.set_qform(aff, code=1)
        img.set_sform(aff, code=1)
        nib.save(img, str(folder / name))
