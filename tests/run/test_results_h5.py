"""results.h5 describes itself, and alone reproduces its run."""

import json
import shutil

import h5py
import numpy as np

from mrisim.cli import main
from mrisim.geometry.grid import pixel_centres_mm
from mrisim.motion.trace_files import write_trace_csv
from mrisim.run.folder import unpack_inputs


def _run_with_trace(tmp_path, small_scenario, write_yaml):
    t = np.linspace(0, 1, 11)
    params = np.zeros((11, 6))
    params[:, 5] = 2.0 * t  # a slow in-plane turn
    write_trace_csv(tmp_path / "trace.csv", t, params)
    small_scenario["image"]["n"] = 32
    small_scenario["acquisition"]["n_spokes"] = 41
    small_scenario["estimators"] = ["oracle", "static", "none"]
    small_scenario["motion"].append({"type": "replay", "file": "trace.csv"})
    path = write_yaml(small_scenario)
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    return out


def test_every_dataset_has_units_and_a_description(tmp_path, small_scenario, write_yaml):
    out = _run_with_trace(tmp_path, small_scenario, write_yaml)
    missing, compressed = [], []
    with h5py.File(out / "results.h5") as f:

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and not name.startswith("inputs"):
                if "units" not in obj.attrs or "description" not in obj.attrs:
                    missing.append(name)
                if obj.compression == "gzip":
                    compressed.append(name)

        f.visititems(visit)
        image = f["estimators/static/image"]
        assert image.attrs["pixel_size_mm"] == 250.0 / 32 and image.attrs["fov_mm"] == 250.0
        assert "row 0 is the top" in image.attrs["axes"]
        x_mm, y_mm = pixel_centres_mm(32, 250.0)
        np.testing.assert_array_equal(image.dims[1][0][()], x_mm)
        np.testing.assert_array_equal(image.dims[0][0][()], y_mm)
        assert f["inputs/files/motion[1].file"].attrs["path"].endswith("trace.csv")
    assert missing == []
    assert "gold/kspace" in compressed and "trajectory/kx" in compressed


def test_the_results_file_alone_reproduces_the_run(tmp_path, small_scenario, write_yaml):
    out = _run_with_trace(tmp_path, small_scenario, write_yaml)
    h5 = tmp_path / "kept.h5"
    shutil.copy(out / "results.h5", h5)
    (tmp_path / "trace.csv").unlink()  # nothing but the results file is left
    (tmp_path / "scenario.yaml").unlink()
    scenario = unpack_inputs(h5, tmp_path / "again")
    again = tmp_path / "again_run"
    assert main(["run", str(scenario), "--out", str(again), "--no-progress"]) == 0
    first = json.loads((out / "metrics.json").read_text())["estimators"]
    second = json.loads((again / "metrics.json").read_text())["estimators"]
    for name in first:
        assert first[name]["nrmse"] == second[name]["nrmse"]
        assert first[name]["rot_err_deg"] == second[name]["rot_err_deg"]
