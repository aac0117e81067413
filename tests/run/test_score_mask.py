"""metrics.mask: scores inside the gold standard's object support, a mask file, or the FOV."""

from __future__ import annotations

import numpy as np
import pytest

from mrisim.errors import MrisimInputError
from mrisim.run.builder import parse_scenario, score_mask
from mrisim.run.metrics import ImageScorer, ScoreMask, nrmse, object_support, ssim


def _images():
    yy, xx = np.mgrid[-16:16, -16:16]
    gold = np.where(xx**2 + yy**2 < 100, 1.0, 0.0) + 0j
    gold[14:18, 14:18] = 0.3  # a dark hole inside the object stays in the support
    image = gold + 0.05 * np.where(np.abs(xx) > 12, 1.0, 0.0)  # error outside the object only
    return gold, image


def test_object_support_is_the_object_with_its_holes():
    gold, _ = _images()
    support = object_support(gold)
    assert support.sum() == np.count_nonzero(np.abs(gold) > 0.1)
    gold[15, 15] = 0.0
    assert object_support(gold)[15, 15]


def test_masked_scores_ignore_what_lies_outside():
    gold, image = _images()
    inside = ScoreMask(rule="object").scorer(gold)
    assert inside.nrmse(image, gold) == pytest.approx(0.0, abs=1e-15)
    whole = ScoreMask().scorer(gold)
    assert whole.mask is None
    assert whole.nrmse(image, gold) == nrmse(image, gold) > 0
    assert whole.ssim(image, gold) == ssim(image, gold)
    # Hand value: the masked NRMSE is the norm ratio over the masked pixels.
    m = np.zeros(gold.shape, dtype=bool)
    m[:, :4] = True
    assert ImageScorer(mask=m).nrmse(image, gold + 1) == pytest.approx(
        np.linalg.norm((image - gold - 1)[m]) / np.linalg.norm((gold + 1)[m])
    )


def test_regions_are_scored_apart():
    gold, image = _images()
    left = np.zeros(gold.shape, dtype=bool)
    left[:, :8] = True
    scorer = ScoreMask(regions={"left": left, "none": np.zeros_like(left)}).scorer(gold + 1)
    out = scorer.by_region(image + 1, gold + 1)
    assert set(out) == {"left"} and out["left"]["nrmse"] > 0


BASE = {"phantom": "shepp_logan3d", "image": {"n": 16}, "estimators": ["oracle"]}


def test_defaults_follow_the_phantom_and_a_file_is_checked(tmp_path):
    from mrisim.phantom.files import load_phantom

    sl = load_phantom("shepp_logan3d")
    assert score_mask(parse_scenario(BASE), sl).rule == "object"
    acr = load_phantom("acr_slice1")
    assert score_mask(parse_scenario({**BASE, "phantom": "acr_slice1"}), acr).rule == "none"
    np.save(tmp_path / "m.npy", np.ones((16, 16), dtype=bool))
    spec = parse_scenario({**BASE, "metrics": {"mask": "m.npy"}}, base_dir=tmp_path)
    assert score_mask(spec, sl).rule == "file"
    np.save(tmp_path / "bad.npy", np.ones((8, 16), dtype=bool))
    spec = parse_scenario({**BASE, "metrics": {"mask": "bad.npy"}}, base_dir=tmp_path)
    with pytest.raises(MrisimInputError, match=r"metrics.mask: .* allowed: the image's \(16, 16\)"):
        score_mask(spec, sl)
    with pytest.raises(MrisimInputError, match="metrics.mask"):
        parse_scenario({**BASE, "metrics": {"mask": "brain"}})
