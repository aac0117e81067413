"""The 3D phantom: its file format, load_phantom's dispatch, and the shipped ACR model."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from mrisim.errors import MrisimInputError
from mrisim.phantom.files import list_phantoms, load_phantom
from mrisim.phantom.phantom2d import Phantom
from mrisim.phantom.phantom3d import Phantom3D

GOOD = {
    "dimensions": 3,
    "slices": {"a": 1.0},
    "shapes": [
        {"type": "prism", "section": {"type": "disk", "radius_mm": 2.0}, "length_mm": 4.0,
         "intensity": 1.0},
    ],
}  # fmt: skip


def _write(tmp_path, data, name="p3.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_load_phantom_dispatches_on_dimensions(tmp_path):
    assert isinstance(load_phantom("acr_slice1"), Phantom)
    acr = load_phantom("acr")
    assert isinstance(acr, Phantom3D) and acr.name == "acr"
    assert "acr" in list_phantoms() and "acr_slice1" in list_phantoms()
    small = load_phantom(_write(tmp_path, GOOD))
    assert small.name == "p3" and small.slice_position_mm("a") == 1.0
    assert small.slice_position_mm(2.5) == 2.5
    with pytest.raises(ValueError, match="named slices: a"):
        small.slice_position_mm("b")


def test_a_2d_file_may_say_dimensions_2(tmp_path):
    data = {"dimensions": 2, "shapes": [{"type": "disk", "radius_mm": 1.0, "intensity": 1.0}]}
    assert isinstance(load_phantom(_write(tmp_path, data)), Phantom)


@pytest.mark.parametrize(
    ("change", "expect"),
    [
        ({"dimensions": 4}, "dimensions: must be 2 or 3"),
        ({"colour": "red"}, "colour: unknown key"),
        ({"shapes": []}, "shapes"),
        ({"shapes": [{**GOOD["shapes"][0], "length_mm": -1.0}]}, "shapes[0].length_mm"),
        ({"shapes": [{**GOOD["shapes"][0], "axis": "w"}]}, "shapes[0].axis"),
        (
            {"shapes": [{**GOOD["shapes"][0], "section": {"type": "disk", "radius_mm": 1.0,
                                                          "intensity": 2.0}}]},
            "a section has no intensity",
        ),
        (
            {"shapes": [{**GOOD["shapes"][0], "section": {"type": "ellipse",
                                                          "semi_axes_mm": [1, 2]}}]},
            "ellipse sections are not supported",
        ),
        (
            {"shapes": [{**GOOD["shapes"][0], "section": {"type": "star"}}]},
            "unknown section type 'star'",
        ),
        (
            {"shapes": [{**GOOD["shapes"][0], "section": {
                "type": "polygon", "vertices_mm": [[0, 0], [2, 0], [1, 0.2], [1, 2]]}}]},
            "must be convex",
        ),
        (
            {"shapes": [{**GOOD["shapes"][0], "section": {"type": "disk", "radius_mm": 0}}]},
            "shapes[0].section.radius_mm",
        ),
        ({"regions": {"box": [1, 0, 0, 1]}}, "xmin < xmax"),
        ({"slices": {"a": "high"}}, "slices.a"),
    ],
)  # fmt: skip
def test_bad_3d_phantom_files_give_one_line_errors(tmp_path, change, expect):
    path = _write(tmp_path, {**GOOD, **change})
    with pytest.raises(MrisimInputError) as err:
        load_phantom(path)
    message = str(err.value)
    assert expect in message and str(path) in message and "\n" not in message


def test_acr_density_at_known_points():
    acr = load_phantom("acr")
    pts = {
        (0.0, 0.0, 50.0): 1.0,  # water at the phantom's centre
        (98.0, 0.0, 0.0): 0.05,  # acrylic wall
        (0.0, 0.0, -27.0): 0.05,  # acrylic end plate
        (0.0, 0.0, -35.0): 0.0,  # outside
        (50.0, 0.0, 0.0): 0.05,  # slice-thickness block (plastic)
        (0.0, 3.0, 0.0): 1.0,  # the top ramp's crossing point (water)
        (30.0, 3.0, 3.0): 1.0,  # top ramp rises 1 mm per 10 mm of x
        (30.0, 3.0, -3.0): 0.05,
        (30.0, -2.5, -3.0): 1.0,  # bottom ramp falls
        (-2.85, 66.0, 0.0): 0.05,  # left bar, above its lower end at y = 65 - z
        (-2.85, 64.0, 0.0): 1.0,
        (-2.85, 64.0, 2.0): 0.05,  # at z = 2 the left bar reaches down to 63
        (2.85, 64.0, -2.0): 0.05,  # and the right bar to 63 at z = -2
        (-17.535 - 3.3, -35.952 - 3.3, 0.0): 1.0,  # a corner hole of the 1.1 mm array
        (-17.535, -35.952, 0.0): 0.05,  # the array's centre lies between holes: plastic
        (-17.535, -35.952, 6.0): 1.0,  # beyond the 11 mm bar: water again
    }
    x, y, z = (np.array(c) for c in zip(*pts, strict=True))
    np.testing.assert_allclose(acr.density(x, y, z), list(pts.values()), atol=1e-12)
    assert acr.z_range_mm == (-30.0, 130.0)
    assert acr.slice_position_mm("slice11") == 100.0


def test_acr_kspace_at_zero_is_the_integral_of_the_density():
    acr = load_phantom("acr")
    volume = np.pi * 95.0**2 * 148.0 + 0.05 * np.pi * (101.0**2 * 160.0 - 95.0**2 * 148.0)
    plastic = -0.95 * (120 * 14 * 20 + 84 * 22 * 11 + 4 * 4 * 15 * 24)
    water_back = 0.95 * (2 * 120 * 2 * 1 + 11 * 16 * np.pi * 2 * (0.55**2 + 0.5**2 + 0.45**2))
    np.testing.assert_allclose(acr.kspace(0.0, 0.0, 0.0), volume + plastic + water_back, rtol=1e-12)
