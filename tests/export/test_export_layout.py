"""Export names that cannot collide, exports that cannot cost the run, what validate refuses.

Files are read back with ismrmrd (``mrd_reader``), nibabel and h5py only.
"""

from __future__ import annotations

import copy
import json

import h5py
import nibabel as nib
import numpy as np
import pytest
import yaml
from conftest import SMALL
from mrd_reader import read_mrd

import mrisim.run.exports
from mrisim.cli import main

#: An estimator labelled like the gold standard, and one like another's complex image.
LABELS = ("gold", "a", "a_complex")


def tiny(estimators, **acquisition):
    sc = copy.deepcopy(SMALL)
    sc["image"] = {"n": 16, "fov_mm": 250.0}
    sc["acquisition"] = {"n_spokes": 12, "tr_ms": 40.0, "ordering": "golden", **acquisition}
    sc["estimators"] = estimators
    return sc


def write(tmp_path, scenario, name="s.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(scenario, sort_keys=False))
    return path


def test_labels_gold_and_a_complex_get_files_of_their_own(tmp_path, capsys):
    """An estimator labelled gold, and labels a and a_complex, beside the gold standard."""
    estimators = [
        {"kind": "static", "name": "gold"},
        {"kind": "none", "name": "a"},
        {"kind": "oracle", "name": "a_complex"},
    ]
    out = tmp_path / "out"
    path = write(tmp_path, tiny(estimators))
    assert main(["run", str(path), "--out", str(out), "--no-progress", "--ismrmrd", "--nifti"]) == 0
    with h5py.File(out / "results.h5", "r") as f:
        kspace = {k: f[f"estimators/{k}/kspace"][()] for k in LABELS}
        images = {k: f[f"estimators/{k}/image"][()] for k in LABELS}
        kspace[None], images[None] = f["gold/kspace"][()], f["gold/image"][()]
    assert not np.allclose(images["gold"], images[None])  # static is not the gold standard
    files = {None: out / "ismrmrd" / "gold.h5"}
    files.update({k: out / "ismrmrd" / "estimators" / f"{k}.h5" for k in LABELS})
    assert len(set(files.values())) == 4 and len(list(out.glob("ismrmrd/**/*.h5"))) == 4
    for label, path in files.items():
        mrd = read_mrd(path)
        assert mrd.user_string("estimator") == ("gold" if label is None else label)
        data = np.array([a.data[0] for a in mrd.spokes])
        np.testing.assert_allclose(data, kspace[label], atol=1e-6 * np.abs(kspace[label]).max())
    folders = {None: out / "nifti" / "gold"}
    folders.update({k: out / "nifti" / "estimators" / k for k in LABELS})
    assert len(list(out.glob("nifti/**/*.nii.gz"))) == 8
    for label, folder in folders.items():
        cplx = np.asanyarray(nib.load(folder / "complex.nii.gz").dataobj)[:, :, 0]
        mag = nib.load(folder / "magnitude.nii.gz").get_fdata()[:, :, 0]
        expected = images[label][::-1, :].T  # data[u, v] = img[N-1-v, u]
        np.testing.assert_allclose(cplx, expected, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(mag, np.abs(expected), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("export", [["--ismrmrd"], ["--nifti"]])
def test_labels_that_differ_only_in_case_are_refused_with_an_export(tmp_path, capsys, export):
    path = write(tmp_path, tiny([{"kind": "none", "name": "A"}, {"kind": "static", "name": "a"}]))
    out = tmp_path / "out"
    assert main(["validate", str(path), "--out", str(out)]) == 0  # no export: results.h5 holds both
    capsys.readouterr()
    assert main(["validate", str(path), "--out", str(out), *export]) == 2
    assert main(["run", str(path), "--out", str(out), "--no-progress", *export]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "differ only in case" in err[0] and str(path) in err[0]
    assert not out.exists()


def test_more_spokes_than_the_mrd_counter_holds_are_refused_before_simulating(tmp_path, capsys):
    scenario = tiny(["none"], n_spokes=70_000, tr_ms=1.0)
    scenario["output"] = {"ismrmrd": True}
    path = write(tmp_path, scenario)
    out = tmp_path / "out"
    assert main(["validate", str(path), "--out", str(out)]) == 2
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "acquisition.n_spokes" in err[1] and "65536" in err[1]
    assert not out.exists()


def test_a_failing_export_costs_only_itself(tmp_path, capsys, monkeypatch):
    """The ISMRMRD export fails after writing part of itself: one line, exit 1, the run kept."""
    real = mrisim.run.exports.write_ismrmrd
    calls = []

    def fail_on_second(path, *args, **kwargs):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        real(path, *args, **kwargs)

    monkeypatch.setattr(mrisim.run.exports, "write_ismrmrd", fail_on_second)
    path = write(tmp_path, tiny(["none", "static"]))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-progress", "--ismrmrd", "--nifti"]) == 1
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mrisim: ISMRMRD export failed")
    assert "No space left on device" in err[0] and "results.h5" in err[0]
    assert "static" in captured.out  # the metrics table was printed
    assert len(calls) == 2  # the gold standard was written, then the export failed
    assert not (out / "ismrmrd").exists()  # no part of it is left
    names = {p.name for p in out.iterdir()}
    assert {"results.h5", "metrics.json", "comparison.png", "poses.png", "nifti"} <= names
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["estimators"]) == {"none", "static"}
    with h5py.File(out / "results.h5", "r") as f:
        assert f["estimators/static/image"].shape == (16, 16)
    assert len(list(out.glob("nifti/**/*.nii.gz"))) == 6
