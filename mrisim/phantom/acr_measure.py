"""ACR slice-thickness and slice-position measurements on a reconstructed slice-1 image.

The ACR large-phantom procedures (``phantoms/acr.yaml`` cites them), done the
way a reader does them on the scanner, on the image grid of
:mod:`mrisim.geometry.grid`:

- **Slice thickness.** Each of the two crossed 1:10 ramps shows as a bright
  strip. Along each strip a profile is taken (the maximum over the ROI's
  height at each x, as pylinac's thickness ROIs do, then a 2 mm moving
  average along the strip); the ramp's mean signal is
  the mean over the middle half of the strip, and the strip's length is
  measured between the outermost crossings of half that mean above the
  plastic's level (the profile's 10th percentile: the plastic gives a faint
  signal in the model, none in a real phantom). With ``top`` and ``bottom``
  those lengths, ``thickness = 0.2 top bottom / (top + bottom)`` (0.2 = 2 x
  the ramp slope 1:10, since a tilt about y lengthens one ramp and shortens
  the other).
- **Slice position.** The two slice-position bars end on crossed 45-degree
  wedges. A profile is taken up each bar (the mean over a 2 mm wide strip);
  the bar's lower end is the first crossing, going up, of half-way between
  the water below the bar and the bar's darkest level. The bar-length
  difference is ``left length - right length = right end - left end`` (the
  bars' upper ends being fixed in the real phantom), positive when the slice
  is displaced towards +z (towards slice 11 of ``acr``), and twice the
  displacement.

Profiles are sampled with linear interpolation at a quarter of a pixel and
crossings are located by linear interpolation between samples. Run as a
command (``python -m mrisim.phantom.acr_measure RESULTS.h5 [--json OUT]``) it
measures the gold standard and every estimator's image of a run.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import map_coordinates, uniform_filter1d

from mrisim.geometry.grid import pixel_size_mm

__all__ = [
    "RampLengths",
    "BarPosition",
    "ramp_length_mm",
    "slice_thickness",
    "bar_lower_end_mm",
    "slice_position",
    "main",
]

#: Strip centres of the two ramps (mm, y up) and the bars' x (mm): ``phantoms/acr.yaml``.
RAMP_Y_MM = (3.0, -2.5)
BAR_X_MM = (-2.85, 2.85)


@dataclass(frozen=True)
class RampLengths:
    """Lengths of the two ramp strips and the thickness they give (mm)."""

    top_mm: float
    bottom_mm: float
    thickness_mm: float


@dataclass(frozen=True)
class BarPosition:
    """Lower ends of the two slice-position bars and what they say (mm)."""

    left_end_mm: float
    right_end_mm: float
    difference_mm: float
    displacement_mm: float


def _sample(image: NDArray, fov_mm: float, x_mm: ArrayLike, y_mm: ArrayLike) -> NDArray:
    """Magnitude image at points (mm), linear interpolation on the grid.py convention."""
    n = image.shape[0]
    d = pixel_size_mm(n, fov_mm)
    col = np.asarray(x_mm, dtype=np.float64) / d + n / 2
    row = n / 2 - 1 - np.asarray(y_mm, dtype=np.float64) / d
    return map_coordinates(np.abs(image), [row, col], order=1, mode="nearest")


def _crossings(x: NDArray, p: NDArray, level: float) -> NDArray[np.float64]:
    """x at which the sampled profile ``p`` crosses ``level``, by linear interpolation."""
    above = p >= level
    idx = np.nonzero(above[1:] != above[:-1])[0]
    frac = (level - p[idx]) / (p[idx + 1] - p[idx])
    return x[idx] + frac * (x[idx + 1] - x[idx])


def ramp_length_mm(
    image: ArrayLike,
    fov_mm: float,
    *,
    y_mm: float,
    x_range_mm: tuple[float, float] = (-56.0, 56.0),
    height_mm: float = 3.0,
    smooth_mm: float = 2.0,
) -> float:
    """Length of one ramp strip at half its mean signal (module docstring).

    Parameters
    ----------
    image : array_like, shape (N, N)
        Reconstruction on the :mod:`mrisim.geometry.grid` convention (magnitude used).
    fov_mm : float
        Field of view.
    y_mm : float
        Centre of the strip's ROI; the ROI is ``height_mm`` tall.
    x_range_mm : (float, float)
        Extent of the ROI along the strip, inside the insert's 120 mm block (the
        strip moves 10 mm along x per mm of slice displacement, so a 50 mm strip
        stays inside the default ROI for displacements up to 3 mm).
    smooth_mm : float
        Width of the moving average along the strip before the crossings are
        found: the streaks of a radial acquisition ripple the strip's profile
        by about 10 %, which a reader averages by eye.

    Returns
    -------
    float
        The length (mm), or NaN if the profile has no strip.
    """
    image = np.asarray(image)
    step = pixel_size_mm(image.shape[0], fov_mm) / 4
    x = np.arange(x_range_mm[0], x_range_mm[1] + step / 2, step)
    rows = np.arange(y_mm - height_mm / 2, y_mm + height_mm / 2 + step / 2, step)
    grid_x, grid_y = np.meshgrid(x, rows, indexing="xy")
    profile = _sample(image, fov_mm, grid_x, grid_y).max(axis=0)
    profile = uniform_filter1d(profile, max(1, round(smooth_mm / step)), mode="nearest")
    base = float(np.percentile(profile, 10))
    half_max = base + 0.5 * (float(profile.max()) - base)
    ends = _crossings(x, profile, half_max)
    if ends.size < 2:
        return math.nan
    lo, hi = ends[0], ends[-1]
    middle = (x >= lo + (hi - lo) / 4) & (x <= hi - (hi - lo) / 4)
    mean = float(profile[middle].mean())
    ends = _crossings(x, profile, base + 0.5 * (mean - base))
    return float(ends[-1] - ends[0]) if ends.size >= 2 else math.nan


def slice_thickness(
    image: ArrayLike, fov_mm: float, *, ramp_y_mm: tuple[float, float] = RAMP_Y_MM
) -> RampLengths:
    """The ACR slice thickness ``0.2 top bottom / (top + bottom)`` from the two ramps."""
    top = ramp_length_mm(image, fov_mm, y_mm=ramp_y_mm[0])
    bottom = ramp_length_mm(image, fov_mm, y_mm=ramp_y_mm[1])
    return RampLengths(top, bottom, 0.2 * top * bottom / (top + bottom))


def bar_lower_end_mm(
    image: ArrayLike,
    fov_mm: float,
    *,
    x_mm: float,
    y_range_mm: tuple[float, float] = (46.0, 92.0),
    water_below_mm: float = 4.0,
    width_mm: float = 2.0,
) -> float:
    """y (mm) of the lower end of a dark bar in water (module docstring).

    The water level is the mean of the profile over its first
    ``water_below_mm``; NaN if the profile never reaches the half-way level.
    """
    image = np.asarray(image)
    step = pixel_size_mm(image.shape[0], fov_mm) / 4
    y = np.arange(y_range_mm[0], y_range_mm[1] + step / 2, step)
    cols = np.arange(x_mm - width_mm / 2, x_mm + width_mm / 2 + step / 2, step)
    grid_x, grid_y = np.meshgrid(cols, y, indexing="xy")
    profile = _sample(image, fov_mm, grid_x, grid_y).mean(axis=1)
    water = float(profile[y <= y_range_mm[0] + water_below_mm].mean())
    level = 0.5 * (water + float(profile.min()))
    ends = _crossings(y, profile, level)
    return float(ends[0]) if ends.size else math.nan


def slice_position(
    image: ArrayLike, fov_mm: float, *, bar_x_mm: tuple[float, float] = BAR_X_MM
) -> BarPosition:
    """The bar-length difference (right end - left end) and the displacement (half of it)."""
    left = bar_lower_end_mm(image, fov_mm, x_mm=bar_x_mm[0])
    right = bar_lower_end_mm(image, fov_mm, x_mm=bar_x_mm[1])
    diff = right - left
    return BarPosition(left, right, diff, diff / 2)


def _measure(image: NDArray, fov_mm: float) -> dict[str, float]:
    ramps = slice_thickness(image, fov_mm)
    bars = slice_position(image, fov_mm)
    return {**asdict(ramps), **{f"bar_{k}": v for k, v in asdict(bars).items()}}


def _label(entry: object) -> str:
    """An estimator entry's label in a resolved scenario (its name, else its kind)."""
    if isinstance(entry, dict):
        return str(entry.get("name") or entry.get("kind"))
    return str(entry)


def main(argv: list[str] | None = None) -> int:
    """Measure the gold standard and each estimator's image of a ``results.h5``."""
    import h5py
    import yaml

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="a run's results.h5")
    parser.add_argument("--json", type=Path, help="write the measurements here as JSON")
    args = parser.parse_args(argv)
    with h5py.File(args.results, "r") as f:
        scenario = yaml.safe_load(f.attrs["scenario_yaml"])
        fov = float(scenario["image"]["fov_mm"])
        images = {"gold standard": f["gold/image"][()]}
        labels = [_label(entry) for entry in scenario.get("estimators", [])]
        order = [k for k in labels if k in f["estimators"]]
        order += sorted(set(f["estimators"]) - set(order))
        images.update({k: f[f"estimators/{k}/image"][()] for k in order})
    table = {name: _measure(img, fov) for name, img in images.items()}
    print(f"{'image':<15} {'top mm':>8} {'bottom mm':>9} {'thick mm':>9} {'bar diff mm':>11}")
    for name, m in table.items():
        print(
            f"{name:<15} {m['top_mm']:8.2f} {m['bottom_mm']:9.2f} {m['thickness_mm']:9.3f} "
            f"{m['bar_difference_mm']:11.2f}"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(table, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
