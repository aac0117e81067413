"""The MNI152 brain: the ICBM152 2009 templates that nilearn ships, as a voxel phantom.

nilearn carries, inside its installed package (``nilearn/datasets/data/``),
the 1 mm ICBM 2009a nonlinear symmetric templates as
``mni_icbm152_{t1,gm,wm}_tal_nlin_sym_09a_converted.nii.gz`` (197 x 233 x 189
voxels, uint8): the skull-stripped T1-weighted average and the grey- and
white-matter probability maps. They are read from there with nibabel, never
downloaded and never copied into this repository. Template: V. S. Fonov et
al., "Unbiased average age-appropriate atlases for pediatric studies",
NeuroImage 54:313-327 (2011), and "Unbiased nonlinear average
age-appropriate brain templates from birth to adulthood", NeuroImage 47:S102
(2009); Copyright (C) 1993-2009 Louis Collins, McConnell Brain Imaging Centre,
Montreal Neurological Institute, McGill University, whose terms allow use,
copying and distribution with the copyright notice and without warranty
(docs/phantoms.md quotes them).

Tissue classes (:class:`~mrisim.phantom.voxels.VoxelPhantom` fractions):
GM and WM are the probability maps (/ 255); the brain is where the T1
template, rescaled to a maximum of 1, exceeds 0.2 (nilearn's
``load_mni152_brain_mask`` rule); CSF is ``1 - GM - WM`` inside the brain,
clipped to ``[0, 1]`` (nilearn ships no CSF map); outside the brain nothing
(no signal). Proton densities and relaxation times from
:mod:`mrisim.phantom.tissue` at the file's field strength; the contrast from
the scenario's sequence (:class:`~mrisim.phantom.tissue.Sequence`).

The phantom frame is MNI space (RAS, mm): x right, y anterior (up in the
displayed axial image), z superior; the origin, about which the motion
rotates the head, is MNI (0, 0, 0) near the anterior commissure.

File format (``phantoms/mni152.yaml``; unknown keys are errors)::

    name: mni152                # optional, default: the file's stem
    dimensions: 3
    kind: mni152
    field_strength_t: 3.0       # 1.5 or 3.0: the tissue table
    slices: {slice1: 18.0}      # named slice positions z (mm)
    regions: {}                 # named display boxes (mm)
    crop_mm: [[-30, 30], [-30, 30], [0, 40]]   # optional: keep only this box of the brain
"""

from __future__ import annotations

import functools
import importlib.util
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import nibabel as nib
import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mrisim.config import format_validation_error
from mrisim.errors import MrisimInputError
from mrisim.phantom.shapes2d import Box, FiniteMm
from mrisim.phantom.tissue import TISSUES
from mrisim.phantom.voxels import VoxelPhantom

__all__ = ["template_dir", "load_mni152", "parse_mni152_file", "BRAIN_THRESHOLD"]

_FILES = {c: f"mni_icbm152_{c}_tal_nlin_sym_09a_converted.nii.gz" for c in ("t1", "gm", "wm")}
#: The brain: the rescaled T1 template above this (nilearn's load_mni152_brain_mask).
BRAIN_THRESHOLD = 0.2


def template_dir() -> Path:
    """The folder of the templates inside the installed nilearn package.

    Raises
    ------
    MrisimInputError
        When nilearn is not installed or lacks the files.
    """
    spec = importlib.util.find_spec("nilearn")
    if spec is None or not spec.submodule_search_locations:
        raise MrisimInputError("phantom mni152 needs nilearn (pip install nilearn); not installed")
    folder = Path(next(iter(spec.submodule_search_locations))) / "datasets" / "data"
    missing = [f for f in _FILES.values() if not (folder / f).is_file()]
    if missing:
        raise MrisimInputError(f"phantom mni152: nilearn at {folder} lacks {', '.join(missing)}")
    return folder


@functools.cache
def _templates() -> tuple[dict[str, NDArray[np.float32]], NDArray[np.float64]]:
    """The three templates as float32 arrays in [0, 1] and their (shared) affine."""
    folder = template_dir()
    arrays: dict[str, NDArray[np.float32]] = {}
    affine = None
    for c, name in _FILES.items():
        img = nib.load(folder / name)
        data = np.asarray(img.dataobj, dtype=np.float32)
        arrays[c] = data / data.max()
        if affine is None:
            affine = img.affine
        elif not np.allclose(affine, img.affine):
            raise MrisimInputError(f"phantom mni152: {name} is not on the T1 template's grid")
    assert affine is not None
    return arrays, np.asarray(affine, dtype=np.float64)


def tissue_fractions() -> tuple[dict[str, NDArray[np.float32]], NDArray[np.float64]]:
    """GM, WM and CSF fractions (module docstring) and the centre (mm) of voxel (0, 0, 0).

    Raises
    ------
    MrisimInputError
        If the templates are not on an axis-aligned isotropic 1 mm grid.
    """
    arrays, affine = _templates()
    if not np.allclose(affine[:3, :3], np.eye(3)):
        raise MrisimInputError("phantom mni152: the templates are not on a 1 mm RAS grid")
    brain = arrays["t1"] > BRAIN_THRESHOLD
    gm, wm = arrays["gm"], arrays["wm"]
    csf = np.where(brain, np.clip(1.0 - gm - wm, 0.0, 1.0), 0.0).astype(np.float32)
    return {"gm": gm, "wm": wm, "csf": csf}, affine[:3, 3].copy()


def load_mni152(
    *,
    name: str = "mni152",
    field_strength_t: float = 3.0,
    slices: Mapping[str, float] | None = None,
    regions: Mapping[str, tuple[float, float, float, float]] | None = None,
    crop_mm: tuple[tuple[float, float], ...] | None = None,
    description: str = "",
) -> VoxelPhantom:
    """The MNI152 brain as a :class:`~mrisim.phantom.voxels.VoxelPhantom` (module docstring).

    ``crop_mm`` keeps the voxels whose centres lie in ``[[x0, x1], [y0, y1],
    [z0, z1]]`` (mm), for small studies and tests.
    """
    fractions, origin = tissue_fractions()
    phantom = VoxelPhantom(
        name=name,
        fractions=dict(fractions),
        tissues=TISSUES[float(field_strength_t)],
        origin_mm=origin,
        voxel_mm=1.0,
        slices=dict(slices or {}),
        regions=dict(regions or {}),
        description=description,
    )
    if crop_mm is None:
        return phantom
    shape = np.asarray(phantom.shape)
    lo = np.clip(np.ceil(np.array([c[0] for c in crop_mm]) - origin), 0, shape).astype(int)
    hi = np.clip(np.floor(np.array([c[1] for c in crop_mm]) - origin) + 1, 0, shape).astype(int)
    return phantom.crop(tuple(lo), tuple(hi))


class _Mni152File(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str | None = None
    dimensions: Literal[3]
    kind: Literal["mni152"]
    description: str = ""
    field_strength_t: Literal[1.5, 3.0] = 3.0
    regions: dict[str, Box] = Field(default_factory=dict)
    slices: dict[str, FiniteMm] = Field(default_factory=dict)
    crop_mm: (
        tuple[tuple[FiniteMm, FiniteMm], tuple[FiniteMm, FiniteMm], tuple[FiniteMm, FiniteMm]]
        | None
    ) = None


def parse_mni152_file(raw: Mapping[str, Any], path: Path) -> VoxelPhantom:
    """Validate an MNI152 phantom file's mapping (``kind: mni152``; module docstring).

    Raises
    ------
    MrisimInputError
        One line naming the file, the field and what is allowed; or when
        nilearn's templates are missing.
    """
    try:
        spec = _Mni152File.model_validate(dict(raw))
    except ValidationError as exc:
        message = format_validation_error(exc, str(path), first_only=True, show_input=True)
        raise MrisimInputError(message) from None
    return load_mni152(
        name=spec.name or path.stem,
        field_strength_t=spec.field_strength_t,
        slices={k: float(v) for k, v in spec.slices.items()},
        regions={k: tuple(float(x) for x in v) for k, v in spec.regions.items()},
        crop_mm=spec.crop_mm,
        description=spec.description,
    )
