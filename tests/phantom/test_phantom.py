"""Analytic phantom k-space against independent numerical integration; file validation.

The reference transform integrates ``exp(-i 2 pi k.r)`` over the shape row by
row: along x the integral over each interval of the row is done in closed form,
and along y Gauss-Legendre quadrature is used, split at the vertices (polygons)
or after the substitution ``y = yc + h sin(t)`` that removes the square-root
end-point singularity (ellipses). Neither uses J1, sinc or the edge formula.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

from mrisim.errors import MrisimInputError
from mrisim.phantom.files import list_phantoms, load_phantom
from mrisim.phantom.phantom2d import (
    Disk,
    DiskArray,
    Ellipse,
    Phantom,
    Polygon,
    Rectangle,
)

RNG_SEED = 20261212


def _row_integral(kx: np.ndarray, x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
    """``int_{x0}^{x1} exp(-i 2 pi kx x) dx`` in the cancellation-free midpoint form."""
    width = x1 - x0
    return width * np.sinc(kx * width) * np.exp(-1j * np.pi * kx * (x0 + x1))


def _ref_polygon(vertices: np.ndarray, kx: float, ky: float, nodes: int = 64) -> complex:
    """Row-by-row integral of a simple polygon (convex or concave)."""
    v = np.asarray(vertices, dtype=float)
    ys = np.unique(v[:, 1])
    gl_x, gl_w = leggauss(nodes)
    edges = list(zip(v, np.roll(v, -1, axis=0), strict=True))
    total = 0.0 + 0.0j
    for y_lo, y_hi in zip(ys[:-1], ys[1:], strict=True):
        y = 0.5 * (y_hi - y_lo) * gl_x + 0.5 * (y_hi + y_lo)
        w = 0.5 * (y_hi - y_lo) * gl_w
        # x of every edge crossing each row y (edges spanning the strip)
        xs = []
        for p, q in edges:
            lo, hi = min(p[1], q[1]), max(p[1], q[1])
            if lo <= y_lo and hi >= y_hi and hi > lo:
                xs.append(p[0] + (y - p[1]) * (q[0] - p[0]) / (q[1] - p[1]))
        xs = np.sort(np.array(xs), axis=0)  # (n_crossings, nodes)
        row = np.zeros(nodes, dtype=complex)
        for j in range(0, len(xs), 2):  # even-odd rule: inside between pairs
            row += _row_integral(np.full(nodes, kx), xs[j], xs[j + 1])
        total += np.sum(w * row * np.exp(-2j * np.pi * ky * y))
    return complex(total)


def _ref_ellipse(a, b, angle_deg, centre, kx, ky, nodes: int = 200) -> complex:
    """Row-by-row integral of a rotated ellipse."""
    t = math.radians(angle_deg)
    c, s = math.cos(t), math.sin(t)
    # points (x, y) with (u/a)^2 + (v/b)^2 <= 1, u = c x + s y, v = -s x + c y (centred)
    # quadratic in x for fixed y: A x^2 + B x + C <= 0
    big_a = (c / a) ** 2 + (s / b) ** 2
    half_h = math.sqrt((a * s) ** 2 + (b * c) ** 2)  # half height of the ellipse
    gl_t, gl_w = leggauss(nodes)
    theta = 0.5 * math.pi * gl_t
    w = 0.5 * math.pi * gl_w * half_h * np.cos(theta)
    y = half_h * np.sin(theta)
    big_b = 2 * y * (c * s / a**2 - s * c / b**2)
    big_c = y**2 * ((s / a) ** 2 + (c / b) ** 2) - 1.0
    disc = np.sqrt(np.maximum(big_b**2 - 4 * big_a * big_c, 0.0))
    x0 = (-big_b - disc) / (2 * big_a)
    x1 = (-big_b + disc) / (2 * big_a)
    row = _row_integral(np.full(nodes, kx), x0, x1)
    val = np.sum(w * row * np.exp(-2j * np.pi * ky * y))
    return complex(val * np.exp(-2j * np.pi * (kx * centre[0] + ky * centre[1])))


def _k_samples(rng: np.random.Generator, n: int = 12, k_max: float = 0.6) -> np.ndarray:
    """Random k points up to k_max (cycles/mm), plus a few near and at zero."""
    pts = rng.uniform(-k_max, k_max, size=(n, 2))
    near = np.array([[0.0, 0.0], [1e-9, -2e-9], [3e-7, 1e-7], [-2e-5, 4e-5], [1e-3, -7e-4]])
    return np.vstack([pts, near])


def _assert_close(got: complex, ref: complex, scale: float, rtol: float = 1e-10) -> None:
    assert abs(got - ref) <= rtol * scale, (got, ref, abs(got - ref) / scale)


@pytest.mark.parametrize(
    ("a", "b", "angle_deg", "centre"),
    [(12.0, 12.0, 0.0, (0.0, 0.0)), (9.0, 4.0, 31.0, (7.5, -12.0)), (3.0, 20.0, -75.0, (-40, 5))],
)
def test_ellipse_and_disk_against_row_integration(a, b, angle_deg, centre):
    rng = np.random.default_rng(RNG_SEED)
    shape = (
        Disk(radius_mm=a, intensity=0.7, centre_mm=centre)
        if a == b
        else Ellipse(semi_axes_mm=(a, b), angle_deg=angle_deg, centre_mm=centre, intensity=0.7)
    )
    area = math.pi * a * b
    assert shape.area == pytest.approx(area, rel=1e-14)
    for kx, ky in _k_samples(rng):
        ref = 0.7 * _ref_ellipse(a, b, angle_deg, centre, kx, ky)
        _assert_close(complex(shape.kspace(kx, ky)), ref, 0.7 * area)


def test_disk_value_at_zero_is_area_and_continuous():
    disk = Disk(radius_mm=95.0, intensity=1.0)
    assert disk.kspace(0.0, 0.0) == pytest.approx(math.pi * 95.0**2, rel=1e-15)
    k = np.array([0.0, 1e-12, 1e-9, 1e-7, 1e-6, 1.6e-6, 1e-5])  # 2 pi R k crosses 1e-3
    vals = disk.kspace(k, 0.0).real
    # Taylor of R J1(2 pi R k)/k = pi R^2 (1 - (pi R k)^2 / 2 + (pi R k)^4 / 12)
    x = np.pi * 95.0 * k
    ref = np.pi * 95.0**2 * (1 - x**2 / 2 + x**4 / 12)
    np.testing.assert_allclose(vals, ref, rtol=1e-13)


def test_rectangle_rotated_shifted_against_polygon_integration():
    rng = np.random.default_rng(RNG_SEED + 1)
    rect = Rectangle(size_mm=(25.0, 4.0), angle_deg=20.0, centre_mm=(3.0, 65.0), intensity=-0.95)
    assert rect.area == pytest.approx(100.0)
    for kx, ky in _k_samples(rng):
        ref = -0.95 * _ref_polygon(rect.vertices_mm, kx, ky)
        _assert_close(complex(rect.kspace(kx, ky)), ref, 0.95 * rect.area)


@pytest.mark.parametrize(
    "vertices",
    [
        # convex pentagon, CCW
        [(0, 0), (30, -5), (40, 20), (15, 35), (-8, 18)],
        # concave "L" given clockwise (reordered on construction)
        [(0, 0), (0, 30), (10, 30), (10, 10), (25, 10), (25, 0)],
        # concave arrow, far from the origin
        [(50, 50), (70, 55), (52, 60), (60, 75), (45, 62)],
    ],
)
def test_polygon_against_row_integration(vertices):
    rng = np.random.default_rng(RNG_SEED + 2)
    poly = Polygon(vertices_mm=tuple(map(tuple, vertices)), intensity=1.3)
    v = np.array(poly.vertices_mm)
    # independent area (shoelace on the stored CCW vertices must be positive)
    shoelace = 0.5 * abs(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    assert poly.area == pytest.approx(shoelace, rel=1e-14)
    assert poly.kspace(0.0, 0.0) == pytest.approx(1.3 * shoelace, rel=1e-14)
    for kx, ky in _k_samples(rng):
        ref = 1.3 * _ref_polygon(v, kx, ky)
        _assert_close(complex(poly.kspace(kx, ky)), ref, 1.3 * shoelace)


def test_polygon_near_zero_is_smooth_across_the_series_switch():
    """Values just below and above the Taylor threshold agree with the reference."""
    poly = Polygon(vertices_mm=((0, 0), (25, 0), (25, 2), (0, 2)), intensity=1.0)  # thin strip
    radius = float(np.max(np.hypot(*(np.array(poly.vertices_mm) - [12.5, 1.0]).T)))
    direction = np.array([0.6, 0.8])
    for qr in [0.05, 0.099, 0.1, 0.101, 0.2]:
        k = qr / (2 * np.pi * radius) * direction
        ref = _ref_polygon(np.array(poly.vertices_mm), k[0], k[1])
        _assert_close(complex(poly.kspace(k[0], k[1])), ref, poly.area, rtol=1e-12)


def test_disk_array_equals_its_holes_by_row_integration():
    rng = np.random.default_rng(RNG_SEED + 3)
    arr = DiskArray(
        radius_mm=0.55,
        pitch_mm=2.2,
        n_x=4,
        n_y=3,
        angle_deg=15.0,
        centre_mm=(-17.5, -36.0),
        intensity=0.95,
    )
    centres = arr.centres_mm
    assert centres.shape == (12, 2)
    # lattice geometry by hand: neighbours along the rotated x axis are one pitch apart
    step = centres[1] - centres[0]
    np.testing.assert_allclose(step, 2.2 * np.array([np.cos(np.pi / 12), np.sin(np.pi / 12)]))
    np.testing.assert_allclose(centres.mean(axis=0), [-17.5, -36.0], atol=1e-12)
    for kx, ky in _k_samples(rng, n=6, k_max=1.0):
        ref = sum(0.95 * _ref_ellipse(0.55, 0.55, 0.0, c, kx, ky) for c in centres)
        _assert_close(complex(arr.kspace(kx, ky)), ref, 0.95 * arr.area)


def test_phantom_kspace_sums_shapes_and_keeps_array_shape():
    shapes = (
        Disk(radius_mm=10.0, intensity=1.0),
        Rectangle(size_mm=(4.0, 2.0), centre_mm=(1.0, 2.0), intensity=-1.0),
    )
    ph = Phantom(name="t", shapes=shapes)
    kx = np.linspace(-0.3, 0.3, 24).reshape(2, 3, 4)
    ky = 0.1
    got = ph.kspace(kx, ky)
    assert got.shape == (2, 3, 4) and got.dtype == np.complex128
    ref = np.vectorize(
        lambda a: (
            1.0 * _ref_ellipse(10, 10, 0, (0, 0), a, ky)
            - _ref_polygon(shapes[1].vertices_mm, a, ky)
        )
    )(kx)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * np.pi * 100)


def test_image_area_weighting_and_orientation():
    """Rendered pixels sum to the area; an off-centre disk lands where grid.py says."""
    disk = Disk(radius_mm=10.0, intensity=2.0, centre_mm=(30.0, 50.0))
    ph = Phantom(name="t", shapes=(disk,))
    n, fov = 128, 200.0
    img = ph.image(n, fov, supersample=8)
    pix_area = (fov / n) ** 2
    assert img.sum() * pix_area == pytest.approx(2.0 * disk.area, rel=2e-3)
    # centroid: x = (j - n/2) D, y = (n/2 - 1 - i) D
    ii, jj = np.indices(img.shape)
    d = fov / n
    x_c = ((jj - n / 2) * d * img).sum() / img.sum()
    y_c = ((n / 2 - 1 - ii) * d * img).sum() / img.sum()
    assert x_c == pytest.approx(30.0, abs=0.05)
    assert y_c == pytest.approx(50.0, abs=0.05)
    assert img[: n // 2].sum() > 0.99 * img.sum()  # y > 0 is the top half (row 0 at the top)


# --------------------------------------------------------------------------------------
# The shipped ACR phantom
# --------------------------------------------------------------------------------------


def test_acr_slice1_is_listed_and_loads():
    assert "acr_slice1" in list_phantoms()
    ph = load_phantom("acr_slice1")
    assert ph.name == "acr_slice1"
    xmin, xmax, ymin, ymax = ph.regions["resolution_insert"]
    assert xmin < xmax and ymin < ymax
    arrays = [s for s in ph.shapes if isinstance(s, DiskArray)]
    assert sorted({round(2 * a.radius_mm, 3) for a in arrays}) == [0.9, 1.0, 1.1]
    assert len(arrays) == 6 and all(a.n_x == 4 and a.n_y == 4 for a in arrays)
    assert all(a.pitch_mm == pytest.approx(4 * a.radius_mm) for a in arrays)


def test_acr_slice1_water_level_and_holes_in_render():
    ph = load_phantom("acr_slice1")
    img = ph.image(512, 250.0, supersample=2)
    d = 250.0 / 512
    # water a quarter of the way to the wall on the left is 1.0, the wall is dim, outside is 0
    row = 512 // 2 - 1 - round(60.0 / d)  # y = +60 mm (above the inserts, left of the bars)
    assert img[row, 512 // 2 - round(60 / d)] == pytest.approx(1.0)
    assert 0.0 < img[255, 512 // 2 + round(98 / d)] < 0.2  # x = 98 mm: acrylic wall
    assert img[255, 5] == 0.0  # outside the phantom
    # resolution holes: inside the insert there are water pixels and plastic pixels
    xmin, xmax, ymin, ymax = ph.regions["resolution_insert"]
    x = (np.arange(512) - 256) * d
    y = (255 - np.arange(512)) * d
    box = img[np.ix_((y > ymin) & (y < ymax), (x > xmin) & (x < xmax))]
    assert box.min() < 0.2 and box.max() > 0.9


# --------------------------------------------------------------------------------------
# Validation of phantom files
# --------------------------------------------------------------------------------------


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    return path


GOOD_SHAPES = """\
shapes:
  - {type: disk, radius_mm: 90, intensity: 1.0}
  - {type: ellipse, semi_axes_mm: [10, 5], angle_deg: 30, intensity: -0.5}
  - {type: rectangle, size_mm: [10, 2], centre_mm: [0, 40], intensity: -1}
"""


def test_a_good_custom_file_loads_by_path(tmp_path):
    ph = load_phantom(_write(tmp_path, "name: tiny\n" + GOOD_SHAPES))
    assert ph.name == "tiny" and len(ph.shapes) == 3


@pytest.mark.parametrize(
    ("text", "field", "allowed"),
    [
        (
            GOOD_SHAPES + "  - {type: disk, radius_mm: -2, intensity: 1}\n",
            "shapes[3].radius_mm",
            "greater than 0",
        ),
        (
            GOOD_SHAPES + "  - {type: disk, radiuss_mm: 2, intensity: 1}\n",
            "shapes[3].radiuss_mm",
            "allowed keys",
        ),
        (
            GOOD_SHAPES + "  - {type: disk, radius_mm: big, intensity: 1}\n",
            "shapes[3].radius_mm",
            "valid number",
        ),
        (GOOD_SHAPES + "  - {type: star, radius_mm: 2, intensity: 1}\n", "shapes[3]", "disk_array"),
        (GOOD_SHAPES + "colour: red\n", "colour", "allowed keys"),
        (
            GOOD_SHAPES
            + "  - {type: polygon, vertices_mm: [[0,0],[4,0],[4,3],[1,-1]], intensity: 1}\n",
            "shapes[3]",
            "simple",
        ),
        ("shapes: []\n", "shapes", "at least 1"),
        (GOOD_SHAPES + "regions: {box: [1, 0, 0, 1]}\n", "regions.box", "xmin < xmax"),
    ],
)
def test_bad_files_raise_one_line_naming_file_and_field(tmp_path, text, field, allowed):
    path = _write(tmp_path, text)
    with pytest.raises(MrisimInputError) as info:
        load_phantom(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert str(path) in msg
    assert f": {field}:" in msg
    assert allowed in msg


def test_missing_file_and_unknown_name(tmp_path):
    with pytest.raises(MrisimInputError, match="not found"):
        load_phantom(tmp_path / "nope.yaml")
    with pytest.raises(MrisimInputError, match="acr_slice1"):
        load_phantom("no_such_phantom")


def test_invalid_yaml_names_the_line(tmp_path):
    path = _write(tmp_path, "shapes:\n  - {type: disk, radius_mm: [1, \n")
    with pytest.raises(MrisimInputError, match=r"bad\.yaml: not valid YAML at line \d+"):
        load_phantom(path)


def test_phantom_messages_come_from_the_one_formatter(tmp_path):
    """The 2D phantom's wording, through config.format_validation_error's options."""
    cases = [
        (GOOD_SHAPES + "  - {type: star, radius_mm: 2, intensity: 1}\n",
         "shapes[3]: unknown shape type 'star'; allowed: disk, ellipse, rectangle, polygon, "
         "disk_array"),
        (GOOD_SHAPES + "  - {radius_mm: 2, intensity: 1}\n",
         "shapes[3]: missing key 'type'; allowed: disk, ellipse, rectangle, polygon, disk_array"),
        (GOOD_SHAPES + "colour: red\nfoo: 1\n",
         "colour: unknown key; allowed keys: name, description, regions, shapes "
         "[and 1 more error]"),
        (GOOD_SHAPES + "  - {type: disk, radius_mm: -2, intensity: 1}\n",
         "shapes[3].radius_mm: Input should be greater than 0 (got -2)"),
    ]  # fmt: skip
    for text, expected in cases:
        path = _write(tmp_path, text)
        with pytest.raises(MrisimInputError) as info:
            load_phantom(path)
        assert str(info.value) == f"{path}: {expected}"


def test_the_formatter_without_options_lists_every_error():
    from pydantic import BaseModel, ConfigDict, ValidationError

    from mrisim.config import format_validation_error

    class Model(BaseModel):
        model_config = ConfigDict(extra="forbid")
        a: int
        b: list[int]

    with pytest.raises(ValidationError) as info:
        Model.model_validate({"a": "x", "b": [1, "y"], "c": 1})
    assert format_validation_error(info.value, "f.yaml") == (
        "f.yaml: a: Input should be a valid integer, unable to parse string as an integer; "
        "b[1]: Input should be a valid integer, unable to parse string as an integer; "
        "c: unknown key"
    )
