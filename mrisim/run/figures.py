"""Comparison images and pose plots of a run.

Figures are drawn on :class:`matplotlib.figure.Figure` objects and saved
directly, never through pyplot's global state: nothing here changes the
backend a user's session (a notebook) has chosen, and no display is needed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mrisim.geometry.grid import pixel_centres_mm, pixel_size_mm
from mrisim.geometry.so3 import in_plane_angle_rad

__all__ = ["comparison_figure", "pose_figure", "has_through_plane_motion"]


def _extent_mm(n: int, fov_mm: float) -> tuple[float, float, float, float]:
    """imshow extent (left, right, bottom, top) of the grid.py pixel convention."""
    x_mm, y_mm = pixel_centres_mm(n, fov_mm)
    half = pixel_size_mm(n, fov_mm) / 2
    return (x_mm[0] - half, x_mm[-1] + half, y_mm[-1] - half, y_mm[0] + half)


def comparison_figure(
    path: str | Path,
    gold: NDArray,
    panels: Mapping[str, tuple[NDArray, float]],
    *,
    fov_mm: float,
    inset_mm: tuple[float, float, float, float] | None = None,
    title: str | None = None,
    gold_label: str = "gold standard",
    extra_insets: Mapping[str, tuple[float, float, float, float]] | None = None,
    notes: Mapping[str, str] | None = None,
    hybrid_panels: Mapping[str, tuple[NDArray, float]] | None = None,
    hybrid_reference: tuple[str, NDArray, float | None] | None = None,
) -> None:
    """Gold standard and one panel per estimator, each with NRMSE and zoomed insets.

    Parameters
    ----------
    path : path-like
        PNG to write.
    gold : ndarray, shape (N, N)
        Gold-standard reconstruction (magnitude shown).
    panels : mapping of str to (image, nrmse)
        One panel per estimator, in order.
    fov_mm : float
        Field of view, for the axes in mm.
    inset_mm : (xmin, xmax, ymin, ymax), optional
        Region shown zoomed below each panel (the resolution hole arrays).
    title : str, optional
        Figure title.
    gold_label : str
        Caption of the gold-standard panel.
    extra_insets : mapping of str to (xmin, xmax, ymin, ymax), optional
        More zoomed rows below the first inset, one per entry, titled by its
        key (the slice-thickness ramps and slice-position bars of a slice
        acquisition, where through-plane motion shows).
    notes : mapping of str to str, optional
        A further caption line for a panel, by estimator (the through-plane
        residual of a slice acquisition).
    hybrid_panels : mapping of str to (image, nrmse), optional
        A second row: each estimator's hybrid (prospective + retrospective)
        image, under its prospective one (same keys; missing ones left blank),
        with its own insets.
    hybrid_reference : (caption, image, nrmse or None), optional
        What the second row shows under the gold standard (the noise floor);
        blank without it.
    """
    columns = [(gold_label, gold, None), *[(k, im, e) for k, (im, e) in panels.items()]]
    rows: list[list[tuple[str, NDArray, float | None] | None]] = [list(columns)]
    if hybrid_panels is not None:
        second: list[tuple[str, NDArray, float | None] | None] = [hybrid_reference]
        for key in panels:
            image_err = hybrid_panels.get(key)
            second.append(None if image_err is None else (f"{key} hybrid", *image_err))
        rows.append(second)
    insets = [] if inset_mm is None else [("resolution insert", inset_mm)]
    insets += list((extra_insets or {}).items())
    notes = notes or {}
    block = [1.0] + [(b[3] - b[2]) / (b[1] - b[0]) for _, b in insets]
    heights = block * len(rows)
    n_cols = len(columns)
    fig = Figure(figsize=(3.2 * n_cols, 3.2 * sum(heights) + 0.9), layout="constrained")
    axes = fig.subplots(len(heights), n_cols, squeeze=False, gridspec_kw={"height_ratios": heights})
    vmax = float(np.percentile(np.abs(gold), 99.5)) or 1.0
    extent = _extent_mm(gold.shape[0], fov_mm)
    for r, row in enumerate(rows):
        top = r * len(block)
        for col, item in enumerate(row):
            column_axes = axes[top : top + len(block), col]
            if item is None:
                for ax in column_axes:
                    ax.set_axis_off()
                continue
            label, image, err = item
            caption = label if err is None else f"{label}\nNRMSE {err:.3f}"
            if label in notes:
                caption += f"\n{notes[label]}"
            _image_panel(column_axes, np.abs(image), caption, vmax, extent, insets)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)


def _image_panel(
    axes: Sequence, mag: NDArray, caption: str, vmax: float, extent: tuple, insets: list
) -> None:
    """One magnitude panel with its caption, and below it one zoomed view per inset."""
    ax = axes[0]
    ax.imshow(mag, cmap="gray", vmin=0, vmax=vmax, extent=extent, interpolation="nearest")
    ax.set_title(caption, fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])
    for zoom, (name, (x0, x1, y0, y1)) in zip(axes[1:], insets, strict=True):
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="tab:orange", lw=1))
        zoom.imshow(mag, cmap="gray", vmin=0, vmax=vmax, extent=extent, interpolation="nearest")
        zoom.set_xlim(x0, x1)
        zoom.set_ylim(y0, y1)
        zoom.set_xticks([])
        zoom.set_yticks([])
        zoom.set_title(name, fontsize=8)


def has_through_plane_motion(rotations: NDArray[np.float64], translations_mm: NDArray) -> bool:
    """Whether a trajectory rotates about x or y or moves along z at all."""
    tilt = np.abs(rotations[:, 2, :2]).max(initial=0.0) + np.abs(rotations[:, :2, 2]).max(
        initial=0.0
    )
    return bool(tilt > 1e-12 or np.abs(translations_mm[:, 2]).max(initial=0.0) > 1e-12)


def pose_figure(
    path: str | Path,
    t_s: NDArray[np.float64],
    true_rotations: NDArray[np.float64],
    true_translations_mm: NDArray[np.float64],
    estimates: Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
    *,
    title: str | None = None,
    skip: Sequence[str] = ("oracle", "none"),
    through_plane: bool | None = None,
) -> None:
    """True versus estimated pose per spoke.

    Three rows, in-plane angle (deg), x and y translation (mm); with
    ``through_plane`` (by default: when the truth has any rotation about x or
    y or any z translation) six, adding the rotations about x and y (the
    extrinsic x-y-z Euler angles of ``docs/conventions.md``) and the z
    translation. The truth in black, one line per estimator (those in
    ``skip`` left out).
    """
    if through_plane is None:
        through_plane = has_through_plane_motion(true_rotations, true_translations_mm)
    labels = ["in-plane rotation (deg)", "x translation (mm)", "y translation (mm)"]
    if through_plane:
        labels = [
            "in-plane rotation (deg)",
            "rotation about x (deg)",
            "rotation about y (deg)",
            "x translation (mm)",
            "y translation (mm)",
            "z translation (mm)",
        ]
    fig = Figure(figsize=(8, 6.5 if not through_plane else 11.0), layout="constrained")
    axes = fig.subplots(len(labels), 1, sharex=True)

    def rows(rot: NDArray, d: NDArray) -> list[NDArray]:
        angle = np.degrees([in_plane_angle_rad(r) for r in rot])
        if not through_plane:
            return [angle, d[:, 0], d[:, 1]]
        euler = Rotation.from_matrix(rot).as_euler("xyz", degrees=True)
        return [angle, euler[:, 0], euler[:, 1], d[:, 0], d[:, 1], d[:, 2]]

    truth = rows(true_rotations, true_translations_mm)
    for ax, values, label in zip(axes, truth, labels, strict=True):
        ax.plot(t_s, values, color="black", lw=2, label="truth")
        ax.set_ylabel(label)
    for name, (rot, d) in estimates.items():
        if name in skip:
            continue
        for ax, values in zip(axes, rows(rot, d), strict=True):
            ax.plot(t_s, values, lw=0.8, label=name)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
