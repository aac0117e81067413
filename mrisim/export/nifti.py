"""NIfTI images of a run: ``NAME.nii.gz`` (magnitude) and ``NAME_complex.nii.gz`` (complex64).

The image ``img[i, j] = img[y, x]`` of mrisim's grid (``mrisim/geometry/grid.py``:
pixel ``(i, j)`` at ``x = (j - N/2) D``, ``y = (N/2 - 1 - i) D``) is stored
as the NIfTI array ``data[u, v, 0] = img[N - 1 - v, u]`` (``u`` along x,
``v`` along y, i.e. :func:`mrisim.geometry.grid.image_to_modes`), with the affine::

    [[D, 0, 0, -N/2 D],
     [0, D, 0, -N/2 D],
     [0, 0, D, 0     ],
     [0, 0, 0, 1     ]]

so that voxel ``(u, v, 0)`` lies at mrisim's ``(x, y, 0)`` in mm. The world
axes are mrisim's scanner axes, written as the NIfTI scanner frame
(``qform_code = sform_code = 1``, read as RAS by NIfTI tools). The planar
model has no slice thickness; D stands in for it.
"""

from __future__ import annotations

from pathlib import Path

import nibabel as nib
import numpy as np
from numpy.typing import NDArray

from mrisim.geometry.grid import image_to_modes, pixel_size_mm

__all__ = ["affine", "write_nifti"]


def affine(n: int, fov_mm: float) -> NDArray[np.float64]:
    """The voxel-to-mm affine of an N x N image (see the module docstring)."""
    d = pixel_size_mm(n, fov_mm)
    out = np.diag([d, d, d, 1.0])
    out[0, 3] = out[1, 3] = -n / 2 * d
    return out


def write_nifti(folder: Path, label: str, image: NDArray[np.complex128], *, fov_mm: float) -> None:
    """Write ``label.nii.gz`` (magnitude, float32) and ``label_complex.nii.gz`` (complex64)."""
    n = image.shape[0]
    aff = affine(n, fov_mm)
    data = image_to_modes(image)[:, :, None]
    for name, values in ((label, np.abs(data).astype(np.float32)),
                         (f"{label}_complex", data.astype(np.complex64))):  # fmt: skip
        img = nib.Nifti1Image(values, aff)
        img.header.set_xyzt_units("mm", "sec")
        img.set_qform(aff, code=1)
        img.set_sform(aff, code=1)
        nib.save(img, str(Path(folder) / f"{name}.nii.gz"))
