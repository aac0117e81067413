"""The output rule: mrisim writes only new, empty or its own folders, and refuses the rest."""

import fcntl
import json
import os
import signal
import stat
import subprocess

import pytest

from mrisim.cli import main
from mrisim.errors import MrisimInputError
from mrisim.output import (
    FILES_RECORD,
    LOCK_SUFFIX,
    MARKER,
    Interrupted,
    atomic_output_dir,
    check_output_dir,
    deferred_interrupts,
    interrupts_raised,
    is_mrisim_file,
    output_lock,
    record_file,
    remove_stale_partials,
)


@pytest.fixture
def tiny(small_scenario, write_yaml):
    small_scenario["image"]["n"] = 32
    small_scenario["acquisition"]["n_spokes"] = 31
    small_scenario["estimators"] = ["oracle", "static"]
    return small_scenario


def _run(path, *extra):
    return main(["run", str(path), "--no-progress", *extra])


def test_an_existing_folder_of_the_users_is_refused_and_untouched(
    tmp_path, tiny, write_yaml, capsys
):
    mine = tmp_path / "thesis"
    mine.mkdir()
    (mine / "chapter1.tex").write_text("precious")
    assert _run(write_yaml(tiny), "--out", str(mine)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "holds files mrisim did not write (chapter1.tex)" in err
    assert (mine / "chapter1.tex").read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenario.yaml", "thesis"]


@pytest.mark.parametrize("target", [".", ".."])
def test_the_current_folder_and_its_parents_are_refused(
    tmp_path, tiny, write_yaml, target, monkeypatch
):
    path = write_yaml(tiny)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert _run(path, "--out", target) == 2
    assert path.exists() and work.exists()


@pytest.mark.parametrize("name", [".", "..", ".hidden", "a/b", "../up"])
def test_a_scenario_name_is_a_plain_label(tmp_path, tiny, write_yaml, name, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    tiny["name"] = name
    assert _run(write_yaml(tiny)) == 2
    assert "name:" in capsys.readouterr().err
    assert not (tmp_path / "results").exists()


def test_a_file_is_refused_and_left_as_it_was(tmp_path, tiny, write_yaml):
    target = tmp_path / "notes.txt"
    target.write_text("keep me")
    assert _run(write_yaml(tiny), "--out", str(target)) == 2
    assert target.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "scenario.yaml"]


def test_an_earlier_output_is_replaced_but_not_once_the_user_added_a_file(
    tmp_path, tiny, write_yaml
):
    path, out = write_yaml(tiny), tmp_path / "res"
    assert _run(path, "--out", str(out)) == 0
    assert (out / MARKER).is_file()
    first = (out / "metrics.json").stat().st_mtime_ns
    assert _run(path, "--out", str(out)) == 0
    assert (out / "metrics.json").stat().st_mtime_ns != first
    (out / "my_analysis.py").write_text("print('mine')")
    assert _run(path, "--out", str(out)) == 2
    assert (out / "my_analysis.py").exists() and (out / "metrics.json").exists()


def test_an_empty_folder_is_used(tmp_path, tiny, write_yaml):
    out = tmp_path / "empty"
    out.mkdir()
    assert _run(write_yaml(tiny), "--out", str(out)) == 0
    assert (out / "metrics.json").is_file()


def test_a_symbolic_link_is_refused(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    with pytest.raises(MrisimInputError, match="symbolic link"):
        check_output_dir(tmp_path / "link")


def test_folders_and_files_get_the_users_permissions(tmp_path, tiny, write_yaml):
    old = os.umask(0o022)
    try:
        out = tmp_path / "shared"
        assert _run(write_yaml(tiny), "--out", str(out)) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o755
    assert stat.S_IMODE((out / "metrics.json").stat().st_mode) == 0o644


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_an_unwritable_location_is_found_before_simulating(tmp_path, tiny, write_yaml):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert _run(write_yaml(tiny), "--out", str(locked / "res")) == 2
    finally:
        locked.chmod(0o700)


def test_unwritable_location_refused_by_the_check(tmp_path, monkeypatch):
    """As root (CI), os.access says yes to everything: check the rule with access refused."""
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    with pytest.raises(MrisimInputError, match="cannot write in"):
        check_output_dir(tmp_path / "res")


def test_validate_checks_the_same_output_rule(tmp_path, tiny, write_yaml, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "data.csv").write_text("1")
    assert main(["validate", str(write_yaml(tiny)), "--out", str(mine)]) == 2
    assert "holds files mrisim did not write" in capsys.readouterr().err


def test_a_failing_body_leaves_the_old_folder_and_no_partial(tmp_path):
    out = tmp_path / "res"
    with atomic_output_dir(out, kind="test") as tmp:
        (tmp / "a.txt").write_text("1")
    with pytest.raises(KeyboardInterrupt), atomic_output_dir(out, kind="test") as tmp:
        (tmp / "a.txt").write_text("2")
        raise KeyboardInterrupt
    assert (out / "a.txt").read_text() == "1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_a_file_recorded_in_a_run_folder_is_mrisims_there(tmp_path):
    """A sweep table written into a run folder: refused as foreign until recorded."""
    with atomic_output_dir(tmp_path / "run", kind="run") as folder:
        (folder / "metrics.json").write_text("{}")
    table = tmp_path / "run" / "seeds.csv"
    table.write_text("seed\n0\n")
    with pytest.raises(MrisimInputError, match="seeds.csv"):
        check_output_dir(tmp_path / "run")
    record_file(table)
    record_file(table)  # once only
    assert check_output_dir(tmp_path / "run") == (tmp_path / "run").resolve()
    listed = json.loads((tmp_path / "run" / MARKER).read_text())["files"]
    assert listed == ["metrics.json", "seeds.csv"]


def test_a_file_in_a_folder_without_a_marker_stays_the_users(tmp_path):
    (tmp_path / "mine.csv").write_text("a\n")
    record_file(tmp_path / "mine.csv")
    assert not (tmp_path / MARKER).exists()
    with pytest.raises(MrisimInputError, match="mine.csv"):
        check_output_dir(tmp_path)


# --------------------------------------------------------------------------- single files

TRACE_CSV = "t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg\n" + "".join(
    f"{0.1 * i:.1f},{0.01 * i},0,0,0,0,{0.02 * i}\n" for i in range(20)
)


@pytest.fixture
def recording(tmp_path):
    path = tmp_path / "motion.csv"
    path.write_text(TRACE_CSV)
    return path


def _trace(*argv):
    return main(["trace", *map(str, argv)])


@pytest.mark.parametrize(
    ("option", "name", "content"),
    [("--to-csv", "mine.csv", "hand,entered\n1,2\n"), ("--plot", "mine.png", "not a plot")],
)
def test_trace_refuses_a_users_file_and_leaves_it(
    tmp_path, recording, option, name, content, capsys
):
    mine = tmp_path / name
    mine.write_text(content)
    assert _trace(recording, option, mine) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "exists and mrisim did not write it" in err
    assert mine.read_text() == content


def test_trace_refuses_to_write_over_its_input(recording, capsys):
    assert _trace(recording, "--to-csv", recording) == 2
    assert "is the input file" in capsys.readouterr().err
    assert recording.read_text() == TRACE_CSV


def test_trace_refuses_a_missing_folder_and_a_wrong_extension(tmp_path, recording, capsys):
    assert _trace(recording, "--to-csv", tmp_path / "nowhere" / "m.csv") == 2
    assert "the folder" in capsys.readouterr().err and not (tmp_path / "nowhere").exists()
    assert _trace(recording, "--plot", tmp_path / "m.csv") == 2
    assert "does not end in .png" in capsys.readouterr().err
    assert _trace(recording, "--to-csv", tmp_path / "m.png") == 2
    assert "does not end in .csv" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["motion.csv"]


def test_trace_checks_its_outputs_before_reading_the_recording(tmp_path, capsys):
    broken = tmp_path / "broken.csv"
    broken.write_text("not,a,recording\n")
    mine = tmp_path / "mine.png"
    mine.write_text("x")
    assert _trace(broken, "--plot", mine) == 2
    assert "--plot" in capsys.readouterr().err  # the output's refusal, not the file's


def test_trace_replaces_its_own_earlier_files(tmp_path, recording):
    csv_out, png = tmp_path / "m.csv", tmp_path / "m.png"
    assert _trace(recording, "--to-csv", csv_out, "--plot", png) == 0
    first = csv_out.read_text()
    assert _trace(recording, "--to-csv", csv_out, "--plot", png) == 0
    assert csv_out.read_text() == first and png.stat().st_size > 1000
    listed = json.loads((tmp_path / FILES_RECORD).read_text())["files"]
    assert listed == ["m.csv", "m.png"]
    # the folder stays the user's: mrisim may replace these files, not the folder
    with pytest.raises(MrisimInputError, match="holds files mrisim did not write"):
        check_output_dir(tmp_path)
    # and the recording it read stays the user's
    assert not is_mrisim_file(recording)


# --------------------------------------------------------------------------- one writer


def _hold_lock(out):
    """Hold ``out``'s lock file from another open file, as another process would."""
    fd = os.open(out.parent / f".{out.name}{LOCK_SUFFIX}", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.write(fd, b"4242\n")
    return fd


def test_a_second_writer_of_an_output_is_refused_before_simulating(
    tmp_path, tiny, write_yaml, capsys, monkeypatch
):
    out = tmp_path / "res"
    fd = _hold_lock(out)
    simulated = []
    import mrisim.run.builder as builder

    monkeypatch.setattr(builder, "run_scenario", lambda *a, **k: simulated.append(1))
    try:
        assert _run(write_yaml(tiny), "--out", str(out)) == 2
    finally:
        os.close(fd)
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "another mrisim process (pid 4242)" in err
    assert not out.exists() and simulated == []


def test_the_lock_is_reentrant_and_released(tmp_path):
    out = tmp_path / "res"
    with output_lock(out, where="--out"), output_lock(out, where="--out"):
        assert (tmp_path / f".res{LOCK_SUFFIX}").read_text() == f"{os.getpid()}\n"
    assert list(tmp_path.iterdir()) == []
    os.close(_hold_lock(out))  # a lock file whose holder is gone blocks nobody
    with output_lock(out, where="--out"):
        pass


def _dead_pid():
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def test_a_stale_partial_folder_is_removed_by_the_next_run(tmp_path, tiny, write_yaml):
    out = tmp_path / "res"
    stale = tmp_path / f".res.partial-{_dead_pid()}-abc123"
    stale.mkdir()
    (stale / "results.h5").write_bytes(b"\0" * 1000)
    live = tmp_path / f".res.partial-{os.getpid()}-xyz789"  # a running writer's: kept
    live.mkdir()
    assert _run(write_yaml(tiny), "--out", str(out)) == 0
    assert not stale.exists() and live.exists() and (out / "metrics.json").is_file()


def test_a_set_aside_old_output_is_put_back_if_the_new_one_never_came(tmp_path):
    with atomic_output_dir(tmp_path / "res", kind="test") as tmp:
        (tmp / "a.txt").write_text("old")
    old = tmp_path / f".res.old-{_dead_pid()}-abc"
    (tmp_path / "res").rename(old)  # killed between the two renames
    assert remove_stale_partials(tmp_path / "res") == []
    assert (tmp_path / "res" / "a.txt").read_text() == "old" and not old.exists()


def test_deferred_interrupts_hold_a_signal_until_the_block_ends():
    reached = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupts():
            signal.raise_signal(signal.SIGINT)
            reached.append("after the signal")
    assert reached == ["after the signal"]


def test_sigterm_is_raised_as_an_interrupt_under_the_command_line_handlers():
    with pytest.raises(Interrupted) as info, interrupts_raised():
        signal.raise_signal(signal.SIGTERM)
    assert info.value.signum == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
