"""Replays of long recordings: one parse, a vectorised reader, a window, one interpolator.

The references are the line-by-line reader (Python's ``float`` on each cell)
and an interpolation over the whole recording built here with scipy.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from mrisim.errors import MrisimInputError
from mrisim.motion.formats import CsvColumns, load_recording, registry, table
from mrisim.motion.formats.trajectory import RecordedTrajectory
from mrisim.run.builder import check_scenario, parse_scenario, prepare

HEADER = "t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg\n"


def random_walk(n: int, *, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([np.arange(n) * 1e-3, np.cumsum(rng.normal(0, 0.01, (n, 6)), axis=0)])


def write_csv(path, rows: np.ndarray, *, fmt: str = "%.17g") -> None:
    with path.open("w") as fh:
        fh.write(HEADER)
        np.savetxt(fh, rows, delimiter=",", fmt=fmt)


@pytest.fixture(autouse=True)
def _fresh_cache():
    registry._LOADED.clear()
    yield
    registry._LOADED.clear()


def test_a_large_file_reads_as_the_line_by_line_reader_does(tmp_path, monkeypatch):
    path = tmp_path / "big.csv"
    write_csv(path, random_walk(4_000))
    assert path.stat().st_size > table.FAST_BYTES
    fast = load_recording(path, format="csv")
    registry._LOADED.clear()
    monkeypatch.setattr(table, "FAST_BYTES", 10**12)  # every file line by line
    slow = load_recording(path, format="csv")
    np.testing.assert_array_equal(fast.t_s, slow.t_s)
    np.testing.assert_array_equal(fast.rotations, slow.rotations)
    np.testing.assert_array_equal(fast.translations_mm, slow.translations_mm)


def test_a_bad_cell_deep_in_a_large_file_names_its_line(tmp_path):
    path = tmp_path / "big.csv"
    write_csv(path, random_walk(4_000))
    lines = path.read_text().splitlines()
    lines[3_000] = lines[3_000].replace(",", ",x", 1)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MrisimInputError, match="line 3001: expected numbers"):
        load_recording(path, format="csv")


def test_a_time_going_back_in_a_large_file_names_its_line(tmp_path):
    rows = random_walk(4_000)
    rows[2_345, 0] = rows[2_344, 0]
    path = tmp_path / "big.csv"
    write_csv(path, rows)
    with pytest.raises(MrisimInputError, match="line 2347: time"):
        load_recording(path, format="csv")


def test_a_large_whitespace_file_reads_as_the_line_by_line_reader_does(tmp_path, monkeypatch):
    rng = np.random.default_rng(2)
    path = tmp_path / "big.par"
    np.savetxt(path, rng.normal(0, 0.01, (4_000, 6)), fmt="%.17g", header="a comment")
    fast = load_recording(path, sample_period_s=2.0)
    registry._LOADED.clear()
    monkeypatch.setattr(table, "FAST_BYTES", 10**12)
    slow = load_recording(path, sample_period_s=2.0)
    np.testing.assert_array_equal(fast.rotations, slow.rotations)
    np.testing.assert_array_equal(fast.translations_mm, slow.translations_mm)


def scenario_data(path, **replay):
    return {
        "name": "long",
        "phantom": "acr_slice1",
        "image": {"n": 32, "fov_mm": 250.0},
        "acquisition": {"n_spokes": 40, "tr_ms": 5.0},
        "motion": [{"type": "replay", "file": str(path), **replay}],
        "estimators": ["oracle"],
    }


def test_a_run_parses_its_recording_once(tmp_path, monkeypatch):
    path = tmp_path / "rec.csv"
    write_csv(path, random_walk(2_000))
    calls = []
    read = registry.FORMATS["csv"].reader
    info = registry.FORMATS["csv"]
    monkeypatch.setitem(
        registry.FORMATS,
        "csv",
        registry.FormatInfo(
            lambda *a, **k: calls.append(1) or read(*a, **k),
            info.summary,
            info.device_axes,
            info.timed,
            info.zero_at_start,
        ),
    )
    scenario = parse_scenario(scenario_data(path), source="s")
    check_scenario(scenario)
    prepare(scenario)
    assert len(calls) == 1


def test_the_oracle_builds_one_interpolator_over_the_window_only(tmp_path, monkeypatch):
    path = tmp_path / "rec.csv"
    write_csv(path, random_walk(40_000))  # 40 s at 1 kHz; the scan plays 0.2 s of it
    sizes = []
    original = Slerp.__init__

    def counting(self, times, rotations):
        sizes.append(len(times))
        original(self, times, rotations)

    monkeypatch.setattr(Slerp, "__init__", counting)
    scenario = parse_scenario(scenario_data(path, time_offset_s=20.0), source="s")
    inputs = prepare(scenario)
    for t in inputs.scanner.spoke_times_s:
        inputs.motion.pose_at(float(t))
    assert len(sizes) <= 2
    assert max(sizes) < 5_000


@pytest.mark.parametrize("interpolation", ["linear", "pchip"])
def test_windowed_poses_equal_an_interpolation_over_the_whole_recording(tmp_path, interpolation):
    rows = random_walk(20_000, seed=4)
    path = tmp_path / "rec.csv"
    write_csv(path, rows)
    rec = load_recording(path, format="csv")
    traj = RecordedTrajectory(rec, interpolation=interpolation, time_offset_s=5.0)
    times = np.linspace(0.0, 0.5, 301)
    rot, d = traj(times)
    # reference: every row converted, interpolated over all of them
    r_all = Rotation.from_euler("xyz", rows[:, 4:], degrees=True).as_matrix()
    d_all = rows[:, 1:4]
    rel = np.einsum("nij,kj->nik", r_all, r_all[0])
    rel_d = d_all - rel @ d_all[0]
    tau = rows[0, 0] + 5.0 + times
    if interpolation == "linear":
        r_t = Slerp(rows[:, 0], Rotation.from_matrix(rel))(tau).as_matrix()
        d_t = np.stack([np.interp(tau, rows[:, 0], rel_d[:, j]) for j in range(3)], axis=1)
        r_ref = Slerp(rows[:, 0], Rotation.from_matrix(rel))([tau[0]]).as_matrix()[0]
        d_ref = np.array([np.interp(tau[0], rows[:, 0], rel_d[:, j]) for j in range(3)])
    else:
        from scipy.interpolate import PchipInterpolator

        rv = PchipInterpolator(rows[:, 0], Rotation.from_matrix(rel).as_rotvec(), axis=0)
        dp = PchipInterpolator(rows[:, 0], rel_d, axis=0)
        r_t, d_t = Rotation.from_rotvec(rv(tau)).as_matrix(), dp(tau)
        r_ref, d_ref = r_t[0], d_t[0]
    want_r = np.einsum("nij,kj->nik", r_t, r_ref)
    want_d = d_t - want_r @ d_ref
    np.testing.assert_allclose(rot, want_r, atol=1e-12)
    np.testing.assert_allclose(d, want_d, atol=1e-9)
    # times far outside the first window grow it and stay exact
    late_rot, _ = traj(np.array([12.0]))
    tau_late = rows[0, 0] + 5.0 + 12.0
    if interpolation == "linear":
        r_late = Slerp(rows[:, 0], Rotation.from_matrix(rel))([tau_late]).as_matrix()[0]
        np.testing.assert_allclose(late_rot[0], r_late @ r_ref.T, atol=1e-12)


def test_a_scan_past_the_recordings_end_is_said_in_one_line(tmp_path, capsys):
    path = tmp_path / "rec.csv"
    write_csv(path, random_walk(1_000))  # 1 s
    check_scenario(parse_scenario(scenario_data(path, time_offset_s=5.0), source="s.yaml"))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("mrisim: warning: s.yaml: motion[0]:")
    assert "motion-free" in err[0] and "time_offset_s: 5" in err[0]
    check_scenario(parse_scenario(scenario_data(path, time_offset_s=0.9), source="s.yaml"))
    assert "then the last pose holds" in capsys.readouterr().err
    check_scenario(parse_scenario(scenario_data(path), source="s.yaml"))
    assert capsys.readouterr().err == ""


def test_a_column_named_twice_is_refused(tmp_path):
    path = tmp_path / "dup.csv"
    path.write_text(
        "t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg,tx_mm\n0,1,0,0,0,0,0,5\n1,1,0,0,0,0,0,5\n"
    )
    with pytest.raises(MrisimInputError, match="names column 'tx_mm' 2 times"):
        load_recording(path, format="csv")


def test_radian_columns_are_held_to_a_plausible_range(tmp_path):
    path = tmp_path / "rad.csv"
    path.write_text("t,x,y,z,a,b,c\n0,0,0,0,0,0,0\n1,0,0,0,30,0,0\n")
    cols = CsvColumns(
        time="t", translation=("x", "y", "z"), rotation_columns=["a", "b", "c"], angle_unit="rad"
    )
    with pytest.raises(MrisimInputError, match="looks like degrees"):
        load_recording(path, format="csv", columns=cols)
    path.write_text("t,x,y,z,a,b,c\n0,0,0,0,0,0,0\n1,0,0,0,0.5,0,0\n")
    assert load_recording(path, format="csv", columns=cols).n_samples == 2
