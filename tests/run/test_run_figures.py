"""The comparison and pose figures: shared scales, colorbars, scale bars, scores, differences,
named zoom regions, a vector twin; every pose curve visible."""

import numpy as np
import pytest
from matplotlib.colorbar import Colorbar
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from mrisim.run.figures import (
    _crop,
    comparison_figure,
    comparison_plot,
    pose_plot,
    scale_bar_mm,
)

N, FOV_MM = 32, 64.0  # 2 mm pixels
REGION = (-10.0, 10.0, -6.0, 2.0)


def _images():
    rng = np.random.default_rng(0)
    gold = np.zeros((N, N))
    gold[8:24, 8:24] = 1.0
    return gold, {
        "static": (gold + 0.05 * rng.standard_normal((N, N)), 0.051, 0.93),
        "none": (np.roll(gold, 3, axis=1), 0.4321, 0.612345),
    }


@pytest.fixture
def figure():
    gold, panels = _images()
    return comparison_plot(gold, panels, fov_mm=FOV_MM, inset_mm=REGION, title="t"), gold, panels


def _images_of(ax):
    return ax.get_images()


def test_one_intensity_scale_with_a_colorbar_and_scores_on_every_panel(figure):
    fig, gold, _ = figure
    axes = fig.axes
    image_axes = [
        ax for ax in axes if ax.get_title().startswith(("gold standard", "static", "none"))
    ]
    image_axes = [ax for ax in image_axes if not ax.get_title().endswith("- gold")]
    assert len(image_axes) == 3
    limits = {_images_of(ax)[0].get_clim() for ax in image_axes}
    assert limits == {(0.0, float(np.percentile(np.abs(gold), 99.5)))}
    titles = [ax.get_title() for ax in image_axes]
    assert titles[1] == "static\nNRMSE 0.0510  SSIM 0.9300"
    assert titles[2] == "none\nNRMSE 0.4321  SSIM 0.6123"
    colorbars = [ax for ax in axes if isinstance(getattr(ax, "_colorbar", None), Colorbar)]
    labels = sorted(ax.get_ylabel() for ax in colorbars)
    assert labels == ["|estimator| - |gold| (a.u.)", "|image| (a.u.)"]


def test_difference_row_is_estimator_minus_gold_on_a_symmetric_scale(figure):
    fig, gold, panels = figure
    diff_axes = {ax.get_title(): ax for ax in fig.axes if ax.get_title().endswith("- gold")}
    assert set(diff_axes) == {"static - gold", "none - gold"}
    limit = max(
        np.percentile(np.abs(np.abs(im) - np.abs(gold)), 99.5) for im, _, _ in panels.values()
    )
    for name, ax in diff_axes.items():
        art = _images_of(ax)[0]
        assert art.get_clim() == pytest.approx((-limit, limit))
        expected = np.abs(panels[name.split()[0]][0]) - np.abs(gold)
        np.testing.assert_array_equal(art.get_array(), expected)


def test_scale_bars_and_the_named_zoom_region(figure):
    fig, _, _ = figure
    bars = [a for ax in fig.axes for a in ax.artists if isinstance(a, AnchoredSizeBar)]
    texts = sorted({b.txt_label.get_text() for b in bars})
    # 64 mm views get a 10 mm bar, the 20 mm wide zoom a 5 mm one
    assert texts == ["10 mm", "5 mm"]
    zooms = [ax for ax in fig.axes if ax.get_title() == "resolution insert"]
    assert len(zooms) == 3
    assert zooms[0].get_xlim() == (-10.0, 10.0) and zooms[0].get_ylim() == (-6.0, 2.0)
    caption = fig.get_supxlabel()
    assert "orange box: resolution insert, x -10 to 10 mm, y -6 to 2 mm" in caption
    assert "32 x 32 pixels of 2.00 mm" in caption


def test_the_png_gets_a_vector_twin(tmp_path):
    gold, panels = _images()
    panels = {"static": panels["static"]}
    written = comparison_figure(tmp_path / "comparison.png", gold, panels, fov_mm=FOV_MM)
    assert written == [tmp_path / "comparison.png", tmp_path / "comparison.pdf"]
    assert (tmp_path / "comparison.pdf").read_bytes().startswith(b"%PDF")
    svg = comparison_figure(tmp_path / "c.png", gold, panels, fov_mm=FOV_MM, vector_format="svg")
    assert b"<svg" in svg[1].read_bytes()[:500]


def test_scale_bar_lengths_and_crops_by_hand():
    assert scale_bar_mm(250.0) == 50.0  # 62.5 mm a quarter: 50
    assert scale_bar_mm(65.0) == 10.0
    assert scale_bar_mm(1.0) == 0.5
    # 8 pixels of 1 mm, centres -4 ... 3 (x) and 3 ... -4 (y, row 0 on top)
    image = np.arange(64.0).reshape(8, 8)
    part, extent = _crop(image, 8.0, (0.2, 1.8, -1.2, 0.4))
    assert extent == (-0.5, 2.5, -1.5, 0.5)  # x centres 0, 1, 2; y centres 0, -1
    np.testing.assert_array_equal(part, image[3:5, 4:7])


def test_every_pose_curve_stays_visible_drawn_in_order_of_error():
    t = np.linspace(0.0, 1.0, 50)
    rot = np.broadcast_to(np.eye(3), (50, 3, 3)).copy()
    d = np.zeros((50, 3))
    d[:, 0] = t
    estimates = {
        "good": (rot, d + 0.01),
        "same_as_good": (rot, d + 0.01),  # coincides with "good"
        "bad": (rot, d + 0.5),
        "none": (rot, np.zeros((50, 3))),  # skipped
    }
    fig = pose_plot(t, rot, d, estimates)
    x_axis = fig.axes[1]  # x translation
    lines = {ln.get_label(): ln for ln in x_axis.get_lines()}
    assert set(lines) == {"truth", "good", "same_as_good", "bad"}
    # worst drawn first (lowest), the later ones narrower: the coinciding pair differs in
    # dash pattern and width, so the lower one shows around the upper one
    assert lines["bad"].get_zorder() < lines["good"].get_zorder()
    assert lines["bad"].get_zorder() < lines["same_as_good"].get_zorder()
    pair = [lines["good"], lines["same_as_good"]]
    assert pair[0].get_linewidth() != pair[1].get_linewidth()
    assert pair[0].get_linestyle() != pair[1].get_linestyle()
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend == ["truth", "good", "same_as_good", "bad"]
