"""mrisim figures on a tiny scenarios folder."""

import json

import yaml

from mrisim.cli import main


def test_figures_regenerates_results_and_readme(tmp_path, small_scenario):
    scenarios = tmp_path / "scenarios"
    (scenarios / "sweeps").mkdir(parents=True)
    small_scenario["name"] = "paper_fig2"  # exercises the paper-comparison section
    small_scenario["image"]["n"] = 32
    small_scenario["acquisition"]["n_spokes"] = 51
    small_scenario["estimators"] = ["oracle", "static", "none"]
    (scenarios / "paper_fig2.yaml").write_text(yaml.safe_dump(small_scenario))
    sweep = {
        "name": "seeds",
        "scenario": "../paper_fig2.yaml",
        "output": "../../results/paper_fig2_seeds/seeds.csv",
        "grid": {"seed": {"range": [0, 3]}},
    }
    (scenarios / "sweeps" / "seeds.yaml").write_text(yaml.safe_dump(sweep))
    results = tmp_path / "results"
    argv = ["figures", "--scenarios", str(scenarios), "--results", str(results)]
    assert main([*argv, "--workers", "1", "--no-progress"]) == 0
    assert (results / "paper_fig2" / "comparison.png").is_file()
    summary = json.loads((results / "paper_fig2_seeds" / "seeds_summary.json").read_text())
    assert summary["n_seeds"] == 3 and set(summary["estimators"]) == {"static", "none"}
    readme = (results / "README.md").read_text()
    assert "Experiment 2" in readme and "| static |" in readme
    assert "static - none" in readme and "Regeneration time" in readme
    # a second regeneration replaces what the first wrote, and only that
    assert main([*argv, "--workers", "1", "--no-progress"]) == 0
    (results / "paper_fig2" / "my_notes.txt").write_text("mine")
    assert main([*argv, "--workers", "1", "--no-progress"]) == 2
    assert (results / "paper_fig2" / "my_notes.txt").read_text() == "mine"
