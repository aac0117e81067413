"""The README's quick start in a fresh clone leaves the clone as it was (`git status` clean).

The fast test runs the README's ``mrisim run`` line on a small copy of its scenario
(same name, 32 x 32, 41 spokes; the copy lives outside the clone); the slow one runs the
README's lines as they are, with the clone's own code.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from mrisim.cli import main

REPO = Path(__file__).resolve().parents[2]


def _git(*args: str, cwd: Path) -> str:
    return subprocess.run(
        ["git", *args], cwd=cwd, check=True, capture_output=True, text=True
    ).stdout


def _fresh_clone(tmp_path: Path) -> Path:
    """A clone of this checkout's commit (uncommitted edits are not in it)."""
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    clone = tmp_path / "clone"
    _git("clone", "--quiet", "--no-checkout", str(REPO), str(clone), cwd=tmp_path)
    _git("checkout", "--quiet", _git("rev-parse", "HEAD", cwd=REPO).strip(), cwd=clone)
    assert _git("status", "--porcelain", cwd=clone) == ""
    return clone


def _readme_commands() -> list[str]:
    """The quick start's command lines (the first bash block of the README), comments cut."""
    block = re.search(r"```bash\n(.*?)```", (REPO / "README.md").read_text(), re.S)
    assert block is not None
    return [line.split("#")[0].strip() for line in block.group(1).splitlines() if line.strip()]


def test_the_quick_start_run_leaves_a_fresh_clone_clean(tmp_path, monkeypatch, capsys):
    commands = _readme_commands()
    assert "mrisim run scenarios/quickstart.yaml" in commands
    clone = _fresh_clone(tmp_path)
    scenario = yaml.safe_load((clone / "scenarios" / "quickstart.yaml").read_text())
    scenario["image"]["n"], scenario["acquisition"]["n_spokes"] = 32, 41
    small = tmp_path / "quickstart.yaml"
    small.write_text(yaml.safe_dump(scenario, sort_keys=False))
    monkeypatch.chdir(clone)
    assert main(["run", str(small), "--no-progress"]) == 0
    out = capsys.readouterr().out
    written = clone / "mrisim-runs" / "quickstart"
    assert (written / "metrics.json").is_file() and (written / "comparison.png").is_file()
    assert f"wrote {written}/results.h5" in out  # the run says where it went
    assert _git("status", "--porcelain", cwd=clone) == ""
    assert _git("status", "--porcelain", "--ignored", cwd=clone) == "!! mrisim-runs/\n"


@pytest.mark.slow
def test_the_readme_quick_start_as_written_leaves_a_fresh_clone_clean(tmp_path):
    clone = _fresh_clone(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(clone), "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    for command in _readme_commands()[1:3]:  # warmup and run (pip and pytest are the user's)
        assert command.startswith("mrisim ")
        args = command.split()[1:]
        if args[0] == "run":
            args.append("--no-progress")
        subprocess.run([sys.executable, "-m", "mrisim.cli", *args], cwd=clone, env=env, check=True)
    assert (clone / "mrisim-runs" / "quickstart" / "metrics.json").is_file()
    assert _git("status", "--porcelain", cwd=clone) == ""
