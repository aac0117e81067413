"""Analytic 2D phantoms loaded from YAML: a sum of shapes with exact k-space.

A phantom is a sum of shapes (:mod:`mrisim.phantom.shapes2d`), each the indicator
function of a region times an intensity. Intensities add: a shape adds its
intensity to whatever lies under it, so a water-filled hole in a plastic block
of net intensity 0 inside water of intensity 1 is written as a block of ``-1``
and a hole of ``+1``. The k-space of a phantom is the sum of its shapes'
closed-form transforms, evaluated exactly at any coordinates (no
rasterise-then-FFT).

YAML format (``phantoms/*.yaml``; lengths in mm, angles in degrees under keys
ending in ``_deg``; every key is checked, unknown keys are errors)::

    name: acr_slice1                 # optional, default: the file's stem
    description: free text           # optional
    regions:                         # optional named display boxes (mm)
      resolution_insert: [xmin_mm, xmax_mm, ymin_mm, ymax_mm]
    shapes:                          # at least one
      - {type: disk, centre_mm: [x, y], radius_mm: r, intensity: s}
      - {type: ellipse, centre_mm: [x, y], semi_axes_mm: [a, b], angle_deg: t, intensity: s}
      - {type: rectangle, centre_mm: [x, y], size_mm: [w, h], angle_deg: t, intensity: s}
      - {type: polygon, vertices_mm: [[x0, y0], [x1, y1], ...], intensity: s}
      - {type: disk_array, centre_mm: [x, y], radius_mm: r, pitch_mm: p, n_x: 4, n_y: 4,
         angle_deg: t, intensity: s}

``centre_mm`` defaults to ``[0, 0]`` and ``angle_deg`` to 0 (counter-clockwise
from +x, y up); each shape may carry a ``label`` string. Coordinates are in the
scanner frame of ``docs/conventions.md`` (x right, y up).

A file with ``dimensions: 3`` is a 3D phantom (:mod:`mrisim.phantom.phantom3d`);
:func:`load_phantom` reads both kinds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mrisim.config import load_yaml
from mrisim.errors import MrisimInputError
from mrisim.geometry.grid import pixel_size_mm
from mrisim.phantom.phantom3d import Phantom3D, parse_phantom3d
from mrisim.phantom.shapes2d import (
    ENTRY_BY_TYPE,
    Box,
    Disk,
    DiskArray,
    Ellipse,
    Polygon,
    Rectangle,
    Shape,
    ShapeEntry,
    kspace_sum,
)

__all__ = [
    "Disk",
    "Ellipse",
    "Rectangle",
    "Polygon",
    "DiskArray",
    "Shape",
    "Phantom",
    "load_phantom",
    "list_phantoms",
    "phantoms_dir",
    "phantom_path",
]


# --------------------------------------------------------------------------------------
# The phantom
# --------------------------------------------------------------------------------------

# --------------------------------------------------------------------------------------
# The phantom
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Phantom:
    """A named sum of shapes with exact k-space.

    Attributes
    ----------
    name : str
    shapes : tuple of Shape
    regions : dict of str to (xmin_mm, xmax_mm, ymin_mm, ymax_mm)
        Named display boxes, e.g. ``resolution_insert`` for a zoomed inset.
    description : str
    """

    name: str
    shapes: tuple[Shape, ...]
    regions: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)
    description: str = ""

    def kspace(self, kx: ArrayLike, ky: ArrayLike) -> NDArray[np.complex128]:
        """Exact k-space ``sum_s F_s(k)`` at any coordinates.

        Parameters
        ----------
        kx, ky : array_like
            Spatial frequencies in cycles/mm, any (broadcastable) shape.

        Returns
        -------
        ndarray of complex128, the broadcast shape of ``kx`` and ``ky``
            Units: intensity x mm^2. ``kspace(0, 0)`` is the integral of the
            image (sum of intensity x area).
        """
        return kspace_sum(self.shapes, kx, ky)

    def image(self, n: int, fov_mm: float, *, supersample: int = 4) -> NDArray[np.float64]:
        """Render on the :mod:`mrisim.geometry.grid` convention (``img[y, x]``, row 0 at the top).

        Each pixel is the mean of ``supersample x supersample`` point samples
        spread evenly over its area, an approximation of the area-weighted
        value. For display and masks; the simulation itself uses
        :meth:`kspace`.

        Parameters
        ----------
        n : int
            Matrix size (even).
        fov_mm : float
            Field of view (mm).
        supersample : int, keyword-only
            Samples per pixel along each axis (>= 1).

        Returns
        -------
        ndarray of float64, shape (n, n)
        """
        d = pixel_size_mm(n, fov_mm)
        s = int(supersample)
        if s < 1:
            raise ValueError(f"supersample must be >= 1, got {supersample!r}")
        m = n * s
        sub = (np.arange(m) + 0.5) / s - 0.5  # sample position in pixel units
        x_all = (sub - n / 2) * d  # column j's samples around (j - n/2) D
        y_all = (n / 2 - 1 - sub) * d  # row i's samples around (n/2 - 1 - i) D
        fine = np.zeros((m, m), dtype=np.float64)
        for shape_ in self.shapes:
            xmin, xmax, ymin, ymax = shape_.bbox_mm
            cols = np.nonzero((x_all >= xmin - d) & (x_all <= xmax + d))[0]
            rows = np.nonzero((y_all >= ymin - d) & (y_all <= ymax + d))[0]
            if cols.size == 0 or rows.size == 0:
                continue
            c0, c1, r0, r1 = cols[0], cols[-1] + 1, rows[0], rows[-1] + 1
            xx, yy = np.meshgrid(x_all[c0:c1], y_all[r0:r1], indexing="xy")
            fine[r0:r1, c0:c1] += shape_.intensity * shape_.contains(xx, yy)
        return fine.reshape(n, s, n, s).mean(axis=(1, 3))


# --------------------------------------------------------------------------------------
# File format and loading
# --------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------
# File format and loading
# --------------------------------------------------------------------------------------


class _PhantomFile(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str | None = None
    description: str = ""
    regions: dict[str, Box] = Field(default_factory=dict)
    shapes: list[ShapeEntry] = Field(min_length=1)


def _loc_string(loc: tuple[Any, ...]) -> str:
    """``('shapes', 3, 'disk', 'radius_mm')`` -> ``shapes[3].radius_mm`` (tag dropped)."""
    out = ""
    prev_index = False
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            prev_index = True
            continue
        if prev_index and part in ENTRY_BY_TYPE:
            prev_index = False
            continue  # the discriminated-union tag pydantic puts in the location
        out += f".{part}" if out else str(part)
        prev_index = False
    return out or "(top level)"


def _allowed_keys(loc: tuple[Any, ...], raw: Any) -> str:
    """The keys allowed where an unknown key ``loc`` was found."""
    if len(loc) >= 3 and loc[0] == "shapes" and isinstance(loc[1], int):
        try:
            tag = raw["shapes"][loc[1]]["type"]
        except (KeyError, IndexError, TypeError):
            tag = None
        spec = ENTRY_BY_TYPE.get(tag)
        if spec is not None:
            return ", ".join(spec.model_fields)
    if len(loc) == 1:
        return ", ".join(_PhantomFile.model_fields)
    return "see the phantom file format in mrisim.phantom.phantom2d"


def _format_error(path: Path, err: ValidationError, raw: Any) -> str:
    errors = sorted(err.errors(), key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]  # an unknown key first: it usually explains a "missing" one
    loc = tuple(first["loc"])
    where = _loc_string(loc)
    if first["type"] == "extra_forbidden":
        what = f"unknown key; allowed keys: {_allowed_keys(loc, raw)}"
    elif first["type"] == "union_tag_invalid":
        what = f"unknown shape type {first['input']!r}; allowed: " + ", ".join(ENTRY_BY_TYPE)
    elif first["type"] == "union_tag_not_found":
        what = "missing key 'type'; allowed: " + ", ".join(ENTRY_BY_TYPE)
    else:
        msg = first["msg"].removeprefix("Value error, ")
        got = first.get("input")
        shown = "" if isinstance(got, dict) else f" (got {got!r})"
        what = f"{msg}{shown}"
    more = len(errors) - 1
    tail = f" [and {more} more error{'s' if more > 1 else ''}]" if more else ""
    return f"{path}: {where}: {what}{tail}"


def phantoms_dir() -> Path | None:
    """The directory of the shipped phantoms (repo-root ``phantoms/``), or None if absent.

    Looked up next to the package (a source checkout or editable install), then
    under ``<sys.prefix>/share/mrisim/phantoms`` (a data-files install).
    """
    import sys

    candidates = [
        Path(__file__).resolve().parents[2] / "phantoms",
        Path(sys.prefix) / "share" / "mrisim" / "phantoms",
    ]
    for cand in candidates:
        if cand.is_dir():
            return cand
    return None


def list_phantoms() -> list[str]:
    """Names of the shipped phantoms (file stems in :func:`phantoms_dir`), sorted."""
    root = phantoms_dir()
    if root is None:
        return []
    return sorted(p.stem for p in root.glob("*.yaml"))


def phantom_path(name_or_path: str | Path) -> Path:
    """The file of a shipped phantom name or a phantom path (MrisimInputError if none)."""
    text = str(name_or_path)
    is_path = (
        isinstance(name_or_path, Path)
        or "/" in text
        or "\\" in text
        or text.endswith((".yaml", ".yml"))
    )
    if is_path:
        path = Path(name_or_path).expanduser()
        if not path.is_file():
            raise MrisimInputError(f"{path}: phantom file not found")
        return path
    root = phantoms_dir()
    path = root / f"{text}.yaml" if root is not None else None
    if path is None or not path.is_file():
        known = ", ".join(list_phantoms()) or "none found"
        raise MrisimInputError(
            f"phantom {text!r}: no such shipped phantom; "
            f"allowed: {known}, or a path to a .yaml file"
        )
    return path


def load_phantom(name_or_path: str | Path) -> Phantom | Phantom3D:
    """Load and validate a phantom file, 2D or (with ``dimensions: 3``) 3D.

    Parameters
    ----------
    name_or_path : str or Path
        A bare name (``"acr_slice1"``) looks in :func:`phantoms_dir`; anything
        with a path separator or a ``.yaml``/``.yml`` suffix, or a Path, is a file.

    Returns
    -------
    Phantom or Phantom3D
        A :class:`Phantom` for a 2D file, a :class:`~mrisim.phantom.phantom3d.Phantom3D`
        for a file with ``dimensions: 3``.

    Raises
    ------
    MrisimInputError
        A missing file, invalid YAML, or an invalid entry; the one-line message
        names the file, the field (e.g. ``shapes[3].radius_mm``) and what is allowed.
    """
    path = phantom_path(name_or_path)
    raw = load_yaml(path, what="phantom")
    if not isinstance(raw, Mapping):
        raise MrisimInputError(
            f"{path}: (top level): expected a mapping with keys name, description, regions, shapes"
        )
    if "dimensions" in raw:
        dims = raw["dimensions"]
        if dims == 3 and not isinstance(dims, bool):
            return parse_phantom3d(raw, path)
        if dims != 2 or isinstance(dims, bool):
            raise MrisimInputError(f"{path}: dimensions: must be 2 or 3 (got {dims!r})")
        raw = {k: v for k, v in raw.items() if k != "dimensions"}
    try:
        spec = _PhantomFile.model_validate(raw)
    except ValidationError as exc:
        raise MrisimInputError(_format_error(path, exc, raw)) from None
    return Phantom(
        name=spec.name or path.stem,
        shapes=tuple(s.to_shape() for s in spec.shapes),
        regions={k: tuple(float(x) for x in v) for k, v in spec.regions.items()},
        description=spec.description,
    )
