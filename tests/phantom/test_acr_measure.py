"""ACR slice-thickness and slice-position measurements on gold-standard slice-1 images.

The gold standard of ``phantom: acr`` is the motion-free slice reconstructed
from 402 golden-angle spokes at 256 x 256: the ramps' half-maximum lengths are
ten times the prescribed thickness and the wedge bars' ends move by the slice
offset, so the ACR procedure must return both.
"""

from __future__ import annotations

import numpy as np
import pytest

from mrisim.geometry.pose import Pose
from mrisim.phantom.acr_measure import main, slice_position, slice_thickness
from mrisim.run.builder import prepare
from mrisim.scenario import parse_scenario


def _gold_image(position, thickness=5.0):
    scenario = parse_scenario(
        {
            "name": "acr_gold",
            "phantom": "acr",
            "image": {"n": 256, "fov_mm": 250.0},
            "acquisition": {
                "n_spokes": 402,
                "slice_position": position,
                "slice_thickness_mm": thickness,
            },
            "estimators": ["oracle"],
        }
    )
    prep = prepare(scenario)
    identity = Pose.identity()
    kspace = prep.physics.signal(np.stack([prep.kx, prep.ky]), identity, identity)
    return prep.reconstructor.reconstruct(kspace)


@pytest.mark.parametrize("thickness", [5.0, 4.0])
def test_slice_one_gives_the_prescribed_thickness(thickness):
    ramps = slice_thickness(_gold_image("slice1", thickness), 250.0)
    assert abs(ramps.thickness_mm - thickness) < 0.15  # the ACR criterion is +-0.7 mm
    assert abs(ramps.top_mm - 10 * thickness) < 2.0 and abs(ramps.bottom_mm - 10 * thickness) < 2.0


@pytest.mark.parametrize("offset_mm", [0.0, 1.5, -2.0])
def test_bar_length_difference_follows_a_slice_offset(offset_mm):
    image = _gold_image(offset_mm)
    bars = slice_position(image, 250.0)
    assert abs(bars.difference_mm - 2 * offset_mm) < 0.15
    assert abs(bars.displacement_mm - offset_mm) < 0.08
    # the thickness procedure corrects for the displacement of the crossed ramps
    assert abs(slice_thickness(image, 250.0).thickness_mm - 5.0) < 0.15


def test_command_line_measures_a_results_file(tmp_path, capsys):
    import json

    from mrisim.run.builder import run_scenario
    from mrisim.run.folder import write_results_h5

    scenario = parse_scenario(
        {
            "name": "tiny",
            "phantom": "acr",
            "image": {"n": 128, "fov_mm": 250.0},
            "acquisition": {"n_spokes": 201},
            "estimators": ["oracle"],
        }
    )
    path = tmp_path / "results.h5"
    write_results_h5(path, run_scenario(scenario))
    out = tmp_path / "acr.json"
    assert main([str(path), "--json", str(out)]) == 0
    table = json.loads(out.read_text())
    assert set(table) == {"gold standard", "oracle"}
    assert table["gold standard"] == table["oracle"]
    assert abs(table["oracle"]["bar_difference_mm"]) < 0.3
    assert "thick mm" in capsys.readouterr().out
