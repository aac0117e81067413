"""Phantom files: the shipped phantoms, name or path to file, and loading either kind.

A phantom file is 2D (:mod:`mrisim.phantom.phantom2d`) or, with
``dimensions: 3``, 3D (:mod:`mrisim.phantom.phantom3d`); :func:`load_phantom`
reads the YAML once (:func:`mrisim.config.load_yaml`) and hands the mapping to
the parser of its kind. A bare name is a shipped phantom, a file of
:func:`phantoms_dir`.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path

from mrisim.config import load_yaml
from mrisim.errors import MrisimInputError
from mrisim.phantom.ellipsoids import EllipsoidPhantom, parse_ellipsoid_phantom
from mrisim.phantom.mni152 import parse_mni152_file
from mrisim.phantom.phantom2d import Phantom, parse_phantom2d
from mrisim.phantom.phantom3d import Phantom3D, parse_phantom3d
from mrisim.phantom.voxels import VoxelPhantom

__all__ = ["load_phantom", "list_phantoms", "phantoms_dir", "phantom_path", "AnyPhantom"]

#: What :func:`load_phantom` returns: a 2D phantom or one of the 3D kinds.
AnyPhantom = Phantom | Phantom3D | EllipsoidPhantom | VoxelPhantom

#: The 3D phantom kinds other than prisms, by their file's ``kind`` key.
_KIND_PARSERS = {"ellipsoids": parse_ellipsoid_phantom, "mni152": parse_mni152_file}


def phantoms_dir() -> Path | None:
    """The directory of the shipped phantoms (repo-root ``phantoms/``), or None if absent.

    Looked up next to the package (a source checkout or editable install), then
    under ``<sys.prefix>/share/mrisim/phantoms`` (a data-files install).
    """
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


def load_phantom(name_or_path: str | Path) -> AnyPhantom:
    """Load and validate a phantom file, 2D or (with ``dimensions: 3``) 3D.

    Parameters
    ----------
    name_or_path : str or Path
        A bare name (``"acr_slice1"``) looks in :func:`phantoms_dir`; anything
        with a path separator or a ``.yaml``/``.yml`` suffix, or a Path, is a file.

    Returns
    -------
    Phantom, Phantom3D, EllipsoidPhantom or VoxelPhantom
        A :class:`~mrisim.phantom.phantom2d.Phantom` for a 2D file; for a file
        with ``dimensions: 3``, an :class:`~mrisim.phantom.ellipsoids.EllipsoidPhantom`
        with ``kind: ellipsoids``, a :class:`~mrisim.phantom.voxels.VoxelPhantom`
        with ``kind: mni152`` (the MNI152 brain), a
        :class:`~mrisim.phantom.phantom3d.Phantom3D` (prisms) without ``kind``.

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
            kind = raw.get("kind")
            if kind is None:
                return parse_phantom3d(raw, path)
            if kind not in _KIND_PARSERS:
                allowed = ", ".join(_KIND_PARSERS)
                raise MrisimInputError(
                    f"{path}: kind: unknown 3D phantom kind {kind!r}; allowed: {allowed} "
                    "(or no kind: prisms)"
                )
            return _KIND_PARSERS[kind](raw, path)
        if dims != 2 or isinstance(dims, bool):
            raise MrisimInputError(f"{path}: dimensions: must be 2 or 3 (got {dims!r})")
        raw = {k: v for k, v in raw.items() if k != "dimensions"}
    return parse_phantom2d(raw, path)
