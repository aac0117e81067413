"""``mrisim trace`` and the robust motion-free segmentation of noisy recordings."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mrisim.cli import main
from mrisim.experiments.study.criteria import segment_motion
from mrisim.experiments.study.spec import CriteriaSpec
from mrisim.motion.components import NodMotion, ReplayMotion
from mrisim.motion.model import build_motion
from mrisim.motion.stillness import still_mask
from mrisim.motion.trace_files import read_trace_csv, write_trace_csv

REPO = Path(__file__).resolve().parents[2]
TSV = REPO / "scenarios" / "traces" / "recordings" / "nilearn_desc-confounds_regressors.tsv"


def test_trace_json_plot_and_csv(tmp_path, capsys):
    rc = main(
        [
            "trace",
            str(TSV),
            "--sample-period-s",
            "2",
            "--json",
            "--plot",
            str(tmp_path / "m.png"),
            "--to-csv",
            str(tmp_path / "m.csv"),
        ]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n_samples"] == 30 and summary["duration_s"] == 58.0
    # the largest translation from the first volume, by hand from the file's columns
    rows = np.array([ln.split("\t")[:6] for ln in TSV.read_text().splitlines()[1:]], dtype=float)
    assert 0.1 < summary["max_translation_mm"] < 0.2
    assert (
        0.05
        < summary["max_rotation_deg"]
        < np.degrees(np.abs(rows[:, 3:]).sum(axis=1).max()) + 1e-9
    )
    assert (tmp_path / "m.png").stat().st_size > 1000
    t, params = read_trace_csv(tmp_path / "m.csv")
    np.testing.assert_allclose(t, np.arange(30) * 2.0)
    np.testing.assert_allclose(params[0], 0.0)


def test_trace_bad_file_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "x.pos"
    bad.write_text(
        " Time q1 q2 q3 q4 q5 q6 g error v\n1 0 0 0 0 0 0 1 0 0\n0.5 0 0 0 0 0 0 1 0 0\n"
    )
    assert main(["trace", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "does not increase" in err
    assert main(["trace", str(TSV)]) == 2
    assert "sample-period-s" in capsys.readouterr().err
    assert main(["trace", str(TSV), "--format", "nope"]) == 2


def test_robust_segmentation_on_a_noisy_recording(tmp_path):
    """A still head with one nod, recorded with 0.05 mm / 0.02 deg of white noise at 50 Hz.

    The noise-free rule calls almost every sample moving; smoothing and the
    noise floor recover the still time around the nod (the truth: 2 s of
    nod in 30 s).
    """
    rng = np.random.default_rng(3)
    motion = build_motion(
        [NodMotion(onset_s=10.0, duration_s=2.0, amplitude_deg=2.0, translation_mm=(0, 1, 0))],
        duration_s=30.0,
        rng=rng,
    )
    t = np.arange(0, 30.0, 0.02)
    params = motion.parameters(t)
    params[:, :3] += rng.normal(0, 0.05, (t.size, 3))
    params[:, 3:] += rng.normal(0, 0.02, (t.size, 3))
    write_trace_csv(tmp_path / "noisy.csv", t, params)
    rot, d = ReplayMotion(file=str(tmp_path / "noisy.csv")).trajectory(None)(t)
    old = still_mask(t, rot, d, still_deg_per_s=0.01, still_mm_per_s=0.01)
    assert old.mean() < 0.05
    robust = CriteriaSpec(
        speed_smooth_s=0.5,
        noise_floor_factor=3.0,
        still_deg_per_s=0.01,
        still_mm_per_s=0.01,
        min_still_s=3.0,
        settle_s=0.0,
        warmup_s=0.0,
    )
    seg = segment_motion(t, rot, d, robust)
    truth_moving = (t > 10.0) & (t < 12.0)
    assert seg.mft[~truth_moving].mean() > 0.9
    assert len(seg.movements) == 1
    a, b = seg.movements[0]
    assert 9.0 < t[a] < 10.2 and 11.8 < t[b - 1] < 13.0


def test_default_segmentation_is_the_noise_free_rule():
    """speed_smooth_s = noise_floor_factor = 0 gives exactly the fixed-threshold rule."""
    rng = np.random.default_rng(0)
    motion = build_motion(
        [NodMotion(onset_s=4.0, duration_s=2.0, amplitude_deg=1.0)], duration_s=20.0, rng=rng
    )
    t = np.arange(0, 20.0, 0.02)
    rot, d = motion.rotations_translations(t)
    crit = CriteriaSpec()
    seg = segment_motion(t, rot, d, crit)
    ang = np.abs(np.diff(motion.parameters(t)[:, 3])) / np.diff(t)  # a nod about x only
    fast = ang >= crit.still_deg_per_s
    still = np.ones(t.size, bool)
    still[:-1] &= ~fast
    still[1:] &= ~fast
    np.testing.assert_array_equal(seg.moving, ~still)
