"""The output rule: mrisim writes only new, empty or its own folders, and refuses the rest."""

import json
import os
import stat

import pytest

from mrisim.cli import main
from mrisim.errors import MrisimInputError
from mrisim.output import MARKER, atomic_output_dir, check_output_dir, record_file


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
