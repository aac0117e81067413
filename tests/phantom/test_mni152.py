"""The MNI152 brain from nilearn's templates: tissue classes, contrast, file format."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from mrisim.errors import MrisimInputError
from mrisim.phantom.files import load_phantom
from mrisim.phantom.mni152 import load_mni152
from mrisim.phantom.tissue import T1_WEIGHTED, TISSUES, Sequence, spgr_signal

CROP = ((-20.0, 20.0), (-30.0, 10.0), (10.0, 26.0))


@pytest.fixture(scope="module")
def brain():
    return load_mni152(crop_mm=CROP)


def test_classes_are_fractions_and_csf_lies_inside_the_brain(brain):
    gm, wm, csf = (brain.fractions[c] for c in ("gm", "wm", "csf"))
    assert brain.shape == (41, 41, 17)
    np.testing.assert_array_equal(brain.origin_mm, [-20.0, -30.0, 10.0])
    total = gm + wm + csf
    assert total.min() >= 0.0 and total.max() <= 1.0 + 1e-6
    assert csf.max() > 0.9  # the lateral ventricles are in the crop
    assert wm.max() > 0.9 and gm.max() > 0.9


def test_t1_weighted_default_orders_wm_gm_csf():
    for field in (1.5, 3.0):
        s = {c: spgr_signal(t, T1_WEIGHTED) for c, t in TISSUES[field].items()}
        assert s["wm"] > s["gm"] > s["csf"] > 0


def test_the_sequence_sets_the_contrast(brain):
    """A long-TR, small-flip (proton-density) sequence makes CSF the brightest class."""
    pd_weighted = brain.with_sequence(Sequence(tr_ms=5000.0, flip_angle_deg=10.0, te_ms=2.0))
    s = pd_weighted.class_signals()
    assert s["csf"] > s["gm"] > s["wm"]
    hand = 1.0 * np.sin(np.radians(10)) * (1 - np.exp(-5000 / 4300))
    hand /= 1 - np.cos(np.radians(10)) * np.exp(-5000 / 4300)
    assert s["csf"] == pytest.approx(hand * np.exp(-2.0 / 2000.0), rel=1e-12)
    assert not np.allclose(pd_weighted.values, brain.values)


def test_shipped_file_loads_with_slices():
    brain = load_phantom("mni152")
    assert brain.name == "mni152" and brain.shape == (197, 233, 189)
    assert brain.slice_position_mm("slice1") == 18.0
    assert brain.z_range_mm == (-72.5, 116.5)


def test_bad_file(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump({"dimensions": 3, "kind": "mni152", "field_strength_t": 7}))
    with pytest.raises(MrisimInputError, match="field_strength_t"):
        load_phantom(path)
