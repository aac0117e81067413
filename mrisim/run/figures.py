"""Comparison images and pose plots of a run.

Figures are drawn on :class:`matplotlib.figure.Figure` objects and saved
directly, never through pyplot's global state: nothing here changes the
backend a user's session (a notebook) has chosen, and no display is needed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.image import AxesImage
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mrisim.geometry.grid import pixel_centres_mm, pixel_size_mm
from mrisim.geometry.so3 import in_plane_angle_rad

__all__ = [
    "comparison_figure",
    "comparison_plot",
    "pose_figure",
    "pose_plot",
    "has_through_plane_motion",
    "scale_bar_mm",
]


#: Colours of the zoom regions, in order (drawn on the images, named in the caption).
REGION_COLOURS = ("tab:orange", "tab:cyan", "tab:olive", "tab:pink")

#: Lengths a scale bar may have (mm).
_BAR_LENGTHS_MM = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 25.0, 50.0, 100.0, 200.0)

#: One panel: caption, image, and its (NRMSE, SSIM) against the gold standard (None: it is
#: the reference itself).
PanelItem = tuple[str, NDArray, tuple[float, float] | None]


def _extent_mm(n: int, fov_mm: float) -> tuple[float, float, float, float]:
    """imshow extent (left, right, bottom, top) of the grid.py pixel convention."""
    x_mm, y_mm = pixel_centres_mm(n, fov_mm)
    half = pixel_size_mm(n, fov_mm) / 2
    return (x_mm[0] - half, x_mm[-1] + half, y_mm[-1] - half, y_mm[0] + half)


def _crop(
    image: NDArray, fov_mm: float, box: tuple[float, float, float, float]
) -> tuple[NDArray, tuple[float, float, float, float]]:
    """The pixels of ``image`` that touch ``box`` (xmin, xmax, ymin, ymax in mm), and
    their extent: a zoom embeds only these (small vector files)."""
    n = image.shape[0]
    x_mm, y_mm = pixel_centres_mm(n, fov_mm)
    half = pixel_size_mm(n, fov_mm) / 2
    x0, x1, y0, y1 = box
    cols = np.flatnonzero((x_mm + half > x0) & (x_mm - half < x1))
    rows = np.flatnonzero((y_mm + half > y0) & (y_mm - half < y1))
    if cols.size == 0 or rows.size == 0:  # a region outside the field of view
        return image, _extent_mm(n, fov_mm)
    part = image[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
    extent = (
        x_mm[cols[0]] - half,
        x_mm[cols[-1]] + half,
        y_mm[rows[-1]] - half,
        y_mm[rows[0]] + half,
    )
    return part, extent


def scale_bar_mm(width_mm: float) -> float:
    """A round scale-bar length for a view ``width_mm`` wide: the largest of
    0.5, 1, 2, 5, 10, 20, 25, 50, 100, 200 mm that is at most a quarter of it."""
    fitting = [b for b in _BAR_LENGTHS_MM if b <= width_mm / 4]
    return fitting[-1] if fitting else _BAR_LENGTHS_MM[0]


def _add_scale_bar(ax: Axes, width_mm: float) -> None:
    """A white bar of :func:`scale_bar_mm` with its length, on a dark translucent box (seen on
    bright and dark images alike), in the lower left corner."""
    length = scale_bar_mm(width_mm)
    bar = AnchoredSizeBar(
        ax.transData,
        length,
        f"{length:g} mm",
        "lower left",
        pad=0.25,
        borderpad=0.4,
        sep=2,
        color="white",
        frameon=True,
        size_vertical=width_mm / 80,
        fontproperties={"size": 7},
    )
    bar.patch.set_facecolor("black")
    bar.patch.set_alpha(0.55)
    bar.patch.set_edgecolor("none")
    ax.add_artist(bar)


def _format_scores(scores: tuple[float, float] | None) -> str:
    if scores is None:
        return ""
    nrmse_value, ssim_value = scores
    return f"\nNRMSE {nrmse_value:.4f}  SSIM {ssim_value:.4f}"


def comparison_figure(
    path: str | Path,
    gold: NDArray,
    panels: Mapping[str, tuple[NDArray, float, float]],
    *,
    vector_format: str | None = "pdf",
    **options: Any,
) -> list[Path]:
    """Write :func:`comparison_plot` as a PNG and, beside it, a vector file.

    Parameters
    ----------
    path : path-like
        PNG to write.
    gold, panels, **options
        As :func:`comparison_plot`.
    vector_format : {"pdf", "svg"} or None
        Also write the figure as a vector file beside the PNG (same stem).

    Returns
    -------
    list of Path
        The files written: the PNG, then the vector file.
    """
    fig = comparison_plot(gold, panels, **options)
    png = Path(path)
    fig.savefig(png, dpi=110)
    written = [png]
    if vector_format is not None:
        vector = png.with_suffix(f".{vector_format}")
        fig.set_layout_engine("none")  # the PNG's layout, not computed again
        fig.savefig(vector, dpi=110)
        written.append(vector)
    return written


def comparison_plot(
    gold: NDArray,
    panels: Mapping[str, tuple[NDArray, float, float]],
    *,
    fov_mm: float,
    inset_mm: tuple[float, float, float, float] | None = None,
    title: str | None = None,
    gold_label: str = "gold standard",
    extra_insets: Mapping[str, tuple[float, float, float, float]] | None = None,
    notes: Mapping[str, str] | None = None,
    hybrid_panels: Mapping[str, tuple[NDArray, float, float]] | None = None,
    hybrid_reference: tuple[str, NDArray, float | None, float | None] | None = None,
) -> Figure:
    """Gold standard and one column per estimator, quantitatively readable.

    Rows, per block (prospective; hybrid below it when given): the magnitude
    images on one intensity scale (the gold standard's 99.5th percentile) with
    its colorbar and a millimetre scale bar, each captioned with its NRMSE and
    SSIM against the gold standard; the difference images ``|estimator| -
    |gold|`` on one symmetric scale with its own colorbar; then one zoomed row
    per region, the regions drawn on the images in their colours and named,
    with their extent in mm and the pixel size, in the caption below.

    Parameters
    ----------
    gold : ndarray, shape (N, N)
        Gold-standard reconstruction (magnitude shown).
    panels : mapping of str to (image, nrmse, ssim)
        One column per estimator, in order.
    fov_mm : float
        Field of view, for the axes in mm.
    inset_mm : (xmin, xmax, ymin, ymax), optional
        Region shown zoomed below each panel (the resolution hole arrays).
    title : str, optional
        Figure title.
    gold_label : str
        Caption of the gold-standard panel.
    extra_insets : mapping of str to (xmin, xmax, ymin, ymax), optional
        More zoomed rows below the first inset, one per entry, named by its
        key (the slice-thickness ramps and slice-position bars of a slice
        acquisition, where through-plane motion shows).
    notes : mapping of str to str, optional
        A further caption line for a panel, by estimator (the through-plane
        residual of a slice acquisition).
    hybrid_panels : mapping of str to (image, nrmse, ssim), optional
        A second block: each estimator's hybrid (prospective + retrospective)
        image, under its prospective one (same keys; missing ones left blank).
    hybrid_reference : (caption, image, nrmse or None, ssim or None), optional
        What the second block shows under the gold standard (the noise floor);
        blank without it.
    """
    blocks: list[list[PanelItem | None]] = [
        [(gold_label, gold, None), *[(k, im, (e, q)) for k, (im, e, q) in panels.items()]]
    ]
    if hybrid_panels is not None:
        second: list[PanelItem | None] = [None]
        if hybrid_reference is not None:
            ref_label, ref_image, ref_nrmse, ref_ssim = hybrid_reference
            scores = None if ref_nrmse is None or ref_ssim is None else (ref_nrmse, ref_ssim)
            second = [(ref_label, ref_image, scores)]
        for key in panels:
            entry = hybrid_panels.get(key)
            second.append(None if entry is None else (f"{key} hybrid", entry[0], entry[1:]))
        blocks.append(second)
    regions = [] if inset_mm is None else [("resolution insert", inset_mm)]
    regions += list((extra_insets or {}).items())
    layout = _Layout(gold, fov_mm, regions, notes or {})
    n_cols = len(blocks[0])
    heights = layout.row_heights() * len(blocks)
    fig = Figure(
        figsize=(2.9 * n_cols + 1.2, 2.9 * sum(heights) + 1.2 + 0.25 * len(regions)),
        layout="constrained",
    )
    axes = fig.subplots(len(heights), n_cols, squeeze=False, gridspec_kw={"height_ratios": heights})
    per_block = len(layout.row_heights())
    for b, items in enumerate(blocks):
        layout.draw_block(fig, axes[b * per_block : (b + 1) * per_block], items)
    if title:
        fig.suptitle(title)
    fig.supxlabel(layout.caption(), fontsize=8, wrap=True)
    return fig


class _Layout:
    """The shared scales and regions of a comparison figure, and how a block is drawn."""

    def __init__(
        self,
        gold: NDArray,
        fov_mm: float,
        regions: list[tuple[str, tuple[float, float, float, float]]],
        notes: Mapping[str, str],
    ) -> None:
        self.gold_mag = np.abs(gold)
        self.fov_mm = fov_mm
        self.regions = regions
        self.notes = notes
        self.extent = _extent_mm(gold.shape[0], fov_mm)
        self.vmax = float(np.percentile(self.gold_mag, 99.5)) or 1.0

    def row_heights(self) -> list[float]:
        """Images, differences, then one row per region (its aspect)."""
        return [1.0, 1.0] + [(b[3] - b[2]) / (b[1] - b[0]) for _, b in self.regions]

    def diff_limit(self, items: Sequence[PanelItem | None]) -> float:
        """The symmetric difference scale of a block: the largest 99.5th percentile of
        ``| |estimator| - |gold| |`` over its estimators."""
        limits = [
            float(np.percentile(np.abs(np.abs(item[1]) - self.gold_mag), 99.5))
            for item in items[1:]
            if item is not None
        ]
        return max(limits, default=0.0) or self.vmax / 10

    def caption(self) -> str:
        """What the figure shows, the zoom regions named with their colours and extents."""
        n = self.gold_mag.shape[0]
        lines = [
            f"Top: |image| on one scale (gold standard's 99.5th percentile); "
            f"middle: |estimator| - |gold standard| on a symmetric scale. "
            f"{n} x {n} pixels of {pixel_size_mm(n, self.fov_mm):.2f} mm, FOV {self.fov_mm:g} mm."
        ]
        for (name, (x0, x1, y0, y1)), colour in zip(self.regions, REGION_COLOURS, strict=False):
            lines.append(
                f"{colour.removeprefix('tab:')} box: {name}, x {x0:g} to {x1:g} mm, "
                f"y {y0:g} to {y1:g} mm, zoomed below."
            )
        return "\n".join(lines)

    def draw_block(self, fig: Figure, axes: NDArray, items: Sequence[PanelItem | None]) -> None:
        """One block: images, differences and zooms of every column."""
        limit = self.diff_limit(items)
        image_art = diff_art = None
        for col, item in enumerate(items):
            column = axes[:, col]
            if item is None:
                for ax in column:
                    ax.set_axis_off()
                continue
            label, image, scores = item
            mag = np.abs(image)
            caption = label + _format_scores(scores)
            if label in self.notes:
                caption += f"\n{self.notes[label]}"
            image_art = self._image(column[0], mag, caption)
            if scores is None:  # the reference: nothing to subtract
                column[1].set_axis_off()
                column[1].text(
                    0.5, 0.5, "difference:\n|estimator| - |gold|", ha="center", va="center",
                    transform=column[1].transAxes, fontsize=9,
                )  # fmt: skip
            else:
                diff_art = self._difference(column[1], mag - self.gold_mag, limit, label)
            for zoom, region in zip(column[2:], self.regions, strict=True):
                self._zoom(zoom, mag, region)
        if image_art is not None:
            bar = fig.colorbar(image_art, ax=list(axes[0]), shrink=0.9, pad=0.01)
            bar.set_label("|image| (a.u.)", fontsize=8)
        if diff_art is not None:
            bar = fig.colorbar(diff_art, ax=list(axes[1]), shrink=0.9, pad=0.01)
            bar.set_label("|estimator| - |gold| (a.u.)", fontsize=8)

    def _image(self, ax: Axes, mag: NDArray, caption: str) -> AxesImage:
        art = ax.imshow(
            mag, cmap="gray", vmin=0, vmax=self.vmax, extent=self.extent, interpolation="nearest"
        )
        ax.set_title(caption, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        _add_scale_bar(ax, self.extent[1] - self.extent[0])
        for (name, (x0, x1, y0, y1)), colour in zip(self.regions, REGION_COLOURS, strict=False):
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec=colour, lw=1))
            ax.text(x0, y1, f" {name}", color=colour, fontsize=6, va="bottom", ha="left")
        return art

    def _difference(self, ax: Axes, diff: NDArray, limit: float, label: str) -> AxesImage:
        art = ax.imshow(
            diff, cmap="RdBu_r", vmin=-limit, vmax=limit, extent=self.extent,
            interpolation="nearest",
        )  # fmt: skip
        ax.set_title(f"{label} - gold", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        _add_scale_bar(ax, self.extent[1] - self.extent[0])
        return art

    def _zoom(
        self, ax: Axes, mag: NDArray, region: tuple[str, tuple[float, float, float, float]]
    ) -> None:
        name, (x0, x1, y0, y1) = region
        colour = REGION_COLOURS[self.regions.index(region) % len(REGION_COLOURS)]
        part, extent = _crop(mag, self.fov_mm, (x0, x1, y0, y1))
        ax.imshow(part, cmap="gray", vmin=0, vmax=self.vmax, extent=extent, interpolation="nearest")
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_edgecolor(colour)
            spine.set_linewidth(1.5)
        ax.set_title(name, fontsize=8, color=colour)
        _add_scale_bar(ax, x1 - x0)


def has_through_plane_motion(rotations: NDArray[np.float64], translations_mm: NDArray) -> bool:
    """Whether a trajectory rotates about x or y or moves along z at all."""
    tilt = np.abs(rotations[:, 2, :2]).max(initial=0.0) + np.abs(rotations[:, :2, 2]).max(
        initial=0.0
    )
    return bool(tilt > 1e-12 or np.abs(translations_mm[:, 2]).max(initial=0.0) > 1e-12)


def _curve_styles(n: int) -> list[tuple[str, tuple[float, ...]]]:
    """A colour and a dash pattern per estimator curve (solid first, then dashes and dots)."""
    dashes = [(), (5.0, 2.0), (1.5, 1.5), (6.0, 2.0, 1.5, 2.0), (3.0, 1.0, 1.0, 1.0, 1.0, 1.0)]
    colours = [f"C{i}" for i in range(10)]
    return [(colours[i % len(colours)], dashes[i % len(dashes)]) for i in range(n)]


def pose_figure(path: str | Path, *args: Any, **options: Any) -> None:
    """Write :func:`pose_plot` (same arguments after ``path``) as a PNG."""
    pose_plot(*args, **options).savefig(path, dpi=110)


def pose_plot(
    t_s: NDArray[np.float64],
    true_rotations: NDArray[np.float64],
    true_translations_mm: NDArray[np.float64],
    estimates: Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
    *,
    title: str | None = None,
    skip: Sequence[str] = ("oracle", "none"),
    through_plane: bool | None = None,
) -> Figure:
    """True versus estimated pose per spoke.

    Three rows, in-plane angle (deg), x and y translation (mm); with
    ``through_plane`` (by default: when the truth has any rotation about x or
    y or any z translation) six, adding the rotations about x and y (the
    extrinsic x-y-z Euler angles of ``docs/conventions.md``) and the z
    translation. The truth in black, one line per estimator (those in
    ``skip`` left out), each with its own colour and dash pattern; in each
    row the estimators are drawn in order of their mean error there, worst
    first, the later ones narrower, so that a curve that coincides with
    another is still seen around it.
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
        ax.plot(t_s, values, color="black", lw=2.5, label="truth", zorder=1)
        ax.set_ylabel(label)
    shown = {name: rows(rot, d) for name, (rot, d) in estimates.items() if name not in skip}
    styles = dict(zip(shown, _curve_styles(len(shown)), strict=True))
    for row, ax in enumerate(axes):
        # Worst first, best last (on top); each curve a little wider than the one drawn
        # after it, with its own dash pattern, so a curve under another stays visible.
        errors = {name: float(np.mean(np.abs(v[row] - truth[row]))) for name, v in shown.items()}
        order = sorted(shown, key=lambda name: -errors[name])
        for rank, name in enumerate(order):
            colour, dashes = styles[name]
            width = 0.9 + 1.4 * (len(order) - 1 - rank) / max(len(order) - 1, 1)
            ax.plot(
                t_s, shown[name][row], color=colour, dashes=dashes, lw=width, label=name,
                zorder=2 + rank,
            )  # fmt: skip
    proxies = [Line2D([], [], color="black", lw=2.5)]
    proxies += [Line2D([], [], color=c, dashes=d, lw=1.5) for c, d in styles.values()]
    axes[0].legend(proxies, ["truth", *shown], loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    return fig
