"""The default ``tracker.sigma_vectors``: the orientation noise the marker's points imply."""

import math

import numpy as np
import pytest

from mrisim.cli import main
from mrisim.tracker.spec import TrackerSpec

# The four default points (mm): centroid (0, 0, 55); offsets (60, 0, -15), (-30, +-52, -15),
# (0, 0, 45); squared distances 3825, 3829, 3829, 2025: RMS sqrt(13508 / 4) = sqrt(3377).
DEFAULT_LEVER_ARM_MM = math.sqrt(3377.0)


def test_the_default_is_sigma_mm_over_the_lever_arm_of_the_marker():
    assert TrackerSpec().to_config(5.0).sigma_vectors == pytest.approx(0.1 / DEFAULT_LEVER_ARM_MM)
    # about 0.1 degree on a unit vector (it was sigma_mm, 0.1: about 6 degrees)
    assert math.degrees(TrackerSpec().resolved_sigma_vectors()) == pytest.approx(0.0986, abs=1e-4)
    # it scales with sigma_mm and with the vectors' length, not with the TR
    scaled = TrackerSpec(sigma_mm=0.3, vector_length=20.0).to_config(2.0)
    assert scaled.sigma_vectors == pytest.approx(0.3 * 20.0 / DEFAULT_LEVER_ARM_MM)
    # a marker twice as large knows its orientation twice as well
    big = TrackerSpec(points_mm=[[120, 0, 80], [-60, 104, 80], [-60, -104, 80], [0, 0, 200]])
    assert big.resolved_sigma_vectors() == pytest.approx(0.1 / (2 * DEFAULT_LEVER_ARM_MM))


def test_a_given_sigma_vectors_wins_and_no_vectors_need_none():
    assert TrackerSpec(sigma_vectors=0.1).to_config(5.0).sigma_vectors == 0.1
    assert TrackerSpec(sigma_vectors=0.0).to_config(5.0).sigma_vectors == 0.0
    no_vectors = TrackerSpec(
        points_mm=[[60, 0, 40], [-30, 52, 40], [-30, -52, 40], [0, 0, 100]], vectors=[]
    )
    assert no_vectors.to_config(5.0).vectors.shape == (3, 0)


def test_the_simulated_vector_noise_has_the_default_sigma():
    from mrisim.motion.model import build_motion
    from mrisim.tracker.model import simulate_tracking

    config = TrackerSpec(period_ms=1.0).to_config(5.0)
    still = build_motion([], duration_s=2.0, rng=np.random.default_rng(0))
    _, samples = simulate_tracking(still, config, 2.0, np.random.default_rng(3))
    y = np.array([s.y for s in samples])  # 2001 samples of a still head
    vectors = y[:, 12:] - config.vectors.reshape(-1, order="F")
    assert np.std(vectors) == pytest.approx(0.1 / DEFAULT_LEVER_ARM_MM, rel=0.05)


def test_mrisim_list_shows_the_default(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "sigma_vectors 0.00172 (sigma_mm / the lever arm, 58.1 mm)" in out
    assert "paper_em" in out and "sigma_vectors 0.1]" in out
