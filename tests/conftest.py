import copy

import pytest
import yaml

SMALL = {
    "name": "small",
    "seed": 3,
    "phantom": "acr_slice1",
    "image": {"n": 64, "fov_mm": 250.0},
    "acquisition": {"n_spokes": 101, "tr_ms": 5.0, "ordering": "golden"},
    "motion": [
        {
            "type": "nod",
            "axis": "z",
            "amplitude_deg": 6.0,
            "onset_s": 0.1,
            "duration_s": 0.3,
            "translation_mm": [3.0, -2.0, 0.5],
        }
    ],
    "tracker": {"sigma_mm": 0.1, "sigma_vectors": 0.01},
    "estimators": ["oracle", "none", "static"],
}


@pytest.fixture
def small_scenario():
    """A fast scenario (64 x 64, 101 spokes) as a plain dict to modify."""
    return copy.deepcopy(SMALL)


@pytest.fixture
def write_yaml(tmp_path):
    def write(data, name="scenario.yaml"):
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        return path

    return write
