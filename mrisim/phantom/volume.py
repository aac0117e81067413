"""What every 3D phantom shares beyond its shapes: named slices and the score mask it asks for.

A 3D phantom (the prisms of :mod:`mrisim.phantom.phantom3d`, the ellipsoids of
:mod:`mrisim.phantom.ellipsoids`, the voxels of :mod:`mrisim.phantom.voxels`)
has ``dimensions = 3``, ``name``, ``regions``, ``slices``, ``z_range_mm``,
``kspace(kx, ky, kz)``, ``density(x, y, z)``, ``slice_position_mm(position)``
and ``slab_signal(k, normal, z0_mm, profile, *, quadrature_scale)``: what
:mod:`mrisim.scanner.slice_physics` and the run builder call.
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["named_slice_mm", "SCORE_MASKS"]

#: What a phantom's ``score_mask`` may say: score inside the gold standard's object
#: support, or over the whole field of view (:mod:`mrisim.run.metrics`).
SCORE_MASKS: tuple[str, ...] = ("object", "none")


def named_slice_mm(slices: Mapping[str, float], position: str | float) -> float:
    """The z (mm) of a named slice, or ``position`` itself if it is a number.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the names).
    """
    if isinstance(position, str):
        if position not in slices:
            known = ", ".join(slices) or "none"
            raise ValueError(f"no slice named {position!r} (named slices: {known})")
        return float(slices[position])
    return float(position)
