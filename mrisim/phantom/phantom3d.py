"""Analytic 3D phantoms: a sum of prisms with exact 3D k-space and exact slab signals.

A 3D phantom is a sum of prisms (:mod:`mrisim.phantom.shapes3d`), each an intensity
times the indicator of a 2D cross-section extruded along an axis and placed in
3D. Intensities add, as in 2D phantoms. Its 3D transform
``kspace(kx, ky, kz)`` (cycles/mm, ``F(k) = integral rho(r) exp(-i 2 pi k.r)
dr``) and its slab signals (:meth:`Phantom3D.slab_signal`, used by
:mod:`mrisim.scanner.slice_physics`) are exact at any pose.

YAML format (``phantoms/*.yaml`` with ``dimensions: 3``; lengths in mm, angles
in degrees under keys ending in ``_deg``; unknown keys are errors)::

    name: acr                          # optional, default: the file's stem
    dimensions: 3                      # required: marks a 3D phantom
    description: free text             # optional
    regions:                           # optional named display boxes in the slice plane (mm)
      resolution_insert: [xmin_mm, xmax_mm, ymin_mm, ymax_mm]
    slices:                            # optional named slice positions z (mm)
      slice1: 0.0
    shapes:                            # at least one
      - type: prism
        label: water                   # optional
        section: {type: disk, radius_mm: 95.0}   # disk, rectangle, polygon (convex), disk_array
        axis: z                        # extrusion axis x, y or z (default z)
        length_mm: 148.0               # extent along the axis
        centre_mm: [0.0, 0.0, 50.0]    # default [0, 0, 0]
        rotation_deg: [0.0, 0.0, 0.0]  # optional extra rotation about the centre
        shear: [0.0, 0.0]              # optional: section shift per mm along the axis
        intensity: 0.95

The section is a 2D shape entry of :mod:`mrisim.phantom.shapes2d` without an
``intensity`` (the prism has it), in the coordinates of the plane normal to
the axis, taken in cyclic order: ``(x, y)`` for ``axis: z``, ``(y, z)`` for
``axis: x``, ``(z, x)`` for ``axis: y``; its own ``centre_mm`` offsets it in
that plane. ``rotation_deg = [rx, ry, rz]`` are extrinsic x-y-z Euler angles
(``R = Rz Ry Rx``, as for poses) applied about the prism's centre after the
axis is chosen. ``shear = [s1, s2]`` sweeps the section obliquely: at
distance ``t`` along the axis it is shifted by ``(s1 t, s2 t)`` in its plane
(a parallelepiped for a rectangle section; the prism's matrix is then
``R A [[1, 0, s1], [0, 1, s2], [0, 0, 1]]``, ``A`` the axis frame).
Coordinates are in the phantom's frame, which coincides with the scanner
frame of ``docs/conventions.md`` at the reference pose.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator
from scipy.spatial.transform import Rotation

from mrisim.config import format_validation_error
from mrisim.errors import MrisimInputError
from mrisim.phantom.shapes2d import (
    Box,
    DiskArrayEntry,
    DiskEntry,
    FiniteMm,
    PolygonEntry,
    PositiveMm,
    RectangleEntry,
)
from mrisim.phantom.shapes3d import Prism, PrismGroup
from mrisim.phantom.slice_profile import SliceProfile

__all__ = ["Phantom3D", "parse_phantom3d", "AXIS_FRAMES"]

#: Columns: the section's first and second axes and the extrusion axis, per ``axis``.
AXIS_FRAMES: dict[str, NDArray[np.float64]] = {
    "z": np.eye(3),
    "x": np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
    "y": np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
}


@dataclass(frozen=True)
class Phantom3D:
    """A named sum of prisms with exact 3D k-space and slab signals.

    Attributes
    ----------
    name : str
    shapes : tuple of Prism
    regions : dict of str to (xmin_mm, xmax_mm, ymin_mm, ymax_mm)
        Named display boxes in the slice plane (``resolution_insert`` is the
        comparison figure's zoomed inset).
    slices : dict of str to float
        Named slice positions: z (mm) of the slab centre at the reference pose.
    description : str
    """

    name: str
    shapes: tuple[Prism, ...]
    regions: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)
    slices: dict[str, float] = field(default_factory=dict)
    description: str = ""

    #: Marks a 3D phantom (2D phantoms have no such attribute).
    dimensions = 3

    def __post_init__(self) -> None:
        object.__setattr__(self, "_groups", PrismGroup.of(tuple(self.shapes)))

    def kspace(self, kx: ArrayLike, ky: ArrayLike, kz: ArrayLike) -> NDArray[np.complex128]:
        """Exact 3D Fourier transform at any (broadcastable) coordinates (cycles/mm).

        Units: intensity x mm^3; ``kspace(0, 0, 0)`` is the integral of the density.
        """
        shape = np.broadcast_shapes(np.shape(kx), np.shape(ky), np.shape(kz))
        total = np.zeros(shape, dtype=np.complex128)
        for prism in self.shapes:
            total += prism.kspace(kx, ky, kz)
        return total

    def density(self, x_mm: ArrayLike, y_mm: ArrayLike, z_mm: ArrayLike) -> NDArray[np.float64]:
        """The density at points (mm), any (broadcastable) shapes."""
        shape = np.broadcast_shapes(np.shape(x_mm), np.shape(y_mm), np.shape(z_mm))
        total = np.zeros(shape, dtype=np.float64)
        for prism in self.shapes:
            total += prism.density(x_mm, y_mm, z_mm)
        return total

    @property
    def z_range_mm(self) -> tuple[float, float]:
        """Smallest and largest z of the phantom at the reference pose (mm)."""
        ranges = [p.height_range((0.0, 0.0, 1.0)) for p in self.shapes]
        return min(r[0] for r in ranges), max(r[1] for r in ranges)

    def slab_signal(
        self,
        k: NDArray[np.float64],
        normal: ArrayLike,
        z0_mm: float,
        profile: SliceProfile,
        *,
        quadrature_scale: float = 1.0,
    ) -> NDArray[np.complex128]:
        """``integral rho(u) p(normal.u - z0) exp(-i 2 pi k.u) du`` in the phantom's frame.

        Parameters
        ----------
        k : ndarray, shape (3, n)
            Spatial frequencies (cycles/mm) in the phantom's frame.
        normal : array_like, shape (3,)
            Unit slab normal in the phantom's frame.
        z0_mm : float
            Slab centre along ``normal`` (mm).
        profile : SliceProfile
        quadrature_scale : float, keyword-only
            Multiplies the node counts of every quadrature (convergence studies).

        Returns
        -------
        ndarray of complex128, shape (n,)
        """
        k = np.asarray(k, dtype=np.float64).reshape(3, -1)
        total = np.zeros(k.shape[1], dtype=np.complex128)
        for group in self._groups:
            total += group.slab_transform(
                k, normal, z0_mm, profile, quadrature_scale=quadrature_scale
            )
        return total

    def slice_position_mm(self, position: str | float) -> float:
        """The z (mm) of a named slice, or ``position`` itself if it is a number.

        Raises
        ------
        ValueError
            For an unknown name (the message lists the names).
        """
        if isinstance(position, str):
            if position not in self.slices:
                known = ", ".join(self.slices) or "none"
                raise ValueError(f"no slice named {position!r} (named slices: {known})")
            return float(self.slices[position])
        return float(position)


# --------------------------------------------------------------------------------------
# File format
# --------------------------------------------------------------------------------------

_SECTION_TYPES = {
    "disk": DiskEntry,
    "rectangle": RectangleEntry,
    "polygon": PolygonEntry,
    "disk_array": DiskArrayEntry,
}
_Section = Annotated[
    DiskEntry | RectangleEntry | PolygonEntry | DiskArrayEntry, Field(discriminator="type")
]


class _PrismEntry(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    type: Literal["prism"]
    label: str = ""
    section: _Section
    axis: Literal["x", "y", "z"] = "z"
    length_mm: PositiveMm
    centre_mm: tuple[FiniteMm, FiniteMm, FiniteMm] = (0.0, 0.0, 0.0)
    rotation_deg: tuple[FiniteMm, FiniteMm, FiniteMm] = (0.0, 0.0, 0.0)
    shear: tuple[FiniteMm, FiniteMm] = (0.0, 0.0)
    intensity: FiniteMm

    @field_validator("section", mode="before")
    @classmethod
    def _unit_section(cls, section: Any) -> Any:
        if isinstance(section, Mapping):
            if "intensity" in section:
                raise ValueError("a section has no intensity; give it on the prism")
            if section.get("type") == "ellipse":
                raise ValueError(
                    "ellipse sections are not supported in 3D; allowed: "
                    + ", ".join(_SECTION_TYPES)
                )
            return {**section, "intensity": 1.0}
        return section

    @field_validator("section")
    @classmethod
    def _convex(cls, section: Any) -> Any:
        if isinstance(section, PolygonEntry):
            v = np.asarray(section.vertices_mm, dtype=np.float64)
            edge = np.roll(v, -1, axis=0) - v
            cross = (
                edge[:, 0] * np.roll(edge, -1, axis=0)[:, 1]
                - edge[:, 1] * np.roll(edge, -1, axis=0)[:, 0]
            )
            if not (np.all(cross >= -1e-12) or np.all(cross <= 1e-12)):
                raise ValueError("a prism's polygon section must be convex")
        return section

    def to_prism(self) -> Prism:
        rot = Rotation.from_euler("xyz", self.rotation_deg, degrees=True).as_matrix()
        shear = np.eye(3)
        shear[:2, 2] = self.shear
        return Prism(
            section=self.section.to_shape(),
            length_mm=self.length_mm,
            centre_mm=np.array(self.centre_mm),
            matrix=rot @ AXIS_FRAMES[self.axis] @ shear,
            intensity=self.intensity,
            label=self.label,
        )


class _Phantom3DFile(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str | None = None
    dimensions: Literal[3]
    description: str = ""
    regions: dict[str, Box] = Field(default_factory=dict)
    slices: dict[str, FiniteMm] = Field(default_factory=dict)
    shapes: list[_PrismEntry] = Field(min_length=1)


def parse_phantom3d(raw: Mapping[str, Any], path: Path) -> Phantom3D:
    """Validate a 3D phantom file's mapping (``dimensions: 3``) into a :class:`Phantom3D`.

    Raises
    ------
    MrisimInputError
        One line naming the file, the field (``shapes[3].section.radius_mm``)
        and what is allowed.
    """
    try:
        spec = _Phantom3DFile.model_validate(dict(raw))
    except ValidationError as exc:
        message = format_validation_error(
            exc,
            str(path),
            first_only=True,
            show_input=True,
            union_tags=_SECTION_TYPES,
            tag_name="section type",
        )
        raise MrisimInputError(message) from None
    return Phantom3D(
        name=spec.name or path.stem,
        shapes=tuple(s.to_prism() for s in spec.shapes),
        regions={k: tuple(float(x) for x in v) for k, v in spec.regions.items()},
        slices={k: float(v) for k, v in spec.slices.items()},
        description=spec.description,
    )
