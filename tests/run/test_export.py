"""ISMRMRD and NIfTI exports, read back with the ismrmrd package and nibabel.

The ISMRMRD data are reconstructed here from the file alone (its own
trajectory, header FOV and matrix) with finufft and a ramp density written
from docs/conventions.md, not with mrisim's Reconstructor, and compared with
mrisim's image; the NIfTI affine is checked against mrisim.geometry.grid's pixel
centres.
"""

from __future__ import annotations

import copy

import finufft
import h5py
import ismrmrd
import ismrmrd.xsd
import nibabel as nib
import numpy as np
import pytest
import yaml
from conftest import SMALL

from mrisim.cli import main
from mrisim.geometry.grid import pixel_centres_mm


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    sc = copy.deepcopy(SMALL)
    sc["output"] = {"nifti": True}
    path = root / "small.yaml"
    path.write_text(yaml.safe_dump(sc))
    out = root / "out"
    assert main(["run", str(path), "--out", str(out), "--no-progress", "--ismrmrd"]) == 0
    return out


def read_ismrmrd(path):
    dset = ismrmrd.Dataset(str(path), "dataset", create_if_needed=False)
    try:
        hdr = ismrmrd.xsd.CreateFromDocument(dset.read_xml_header())
        acqs = [dset.read_acquisition(i) for i in range(dset.number_of_acquisitions())]
    finally:
        dset.close()
    return hdr, acqs


def independent_recon(hdr, acqs):
    """Density-compensated adjoint from the file: k = traj / D, ramp weights, finufft type 1."""
    enc = hdr.encoding[0]
    n = enc.reconSpace.matrixSize.x
    d_mm = enc.reconSpace.fieldOfView_mm.x / n
    traj = np.array([a.traj for a in acqs], dtype=np.float64)  # (spokes, samples, 2), cycles/pixel
    data = np.array([a.data[0] for a in acqs]).astype(np.complex128)
    kx, ky = traj[..., 0] / d_mm, traj[..., 1] / d_mm
    n_spokes = traj.shape[0]
    dk = np.hypot(kx[0, 1] - kx[0, 0], ky[0, 1] - ky[0, 0])
    kr = np.hypot(kx, ky)
    w = np.where(kr < dk / 2, dk / 6, kr) * dk * np.pi / n_spokes  # conventions.md, ramp
    modes = finufft.nufft2d1(
        2 * np.pi * d_mm * kx.ravel(), 2 * np.pi * d_mm * ky.ravel(), (w * data).ravel(),
        (n, n), isign=1, eps=1e-12,
    )  # fmt: skip
    # modes[a, b]: x mode a - n/2, y mode b - n/2; pixel (i, j) has y mode n/2 - 1 - i
    return modes.T[::-1, :]


def test_ismrmrd_files_round_trip_and_reconstruct(exported):
    files = sorted(p.name for p in (exported / "ismrmrd").iterdir())
    assert files == ["gold.h5", "none.h5", "oracle.h5", "static.h5"]
    with h5py.File(exported / "results.h5", "r") as f:
        results = {k: f["estimators"][k]["kspace"][()] for k in ("none", "static")}
        results["gold"] = f["gold"]["kspace"][()]
        images = {k: f["estimators"][k]["image"][()] for k in ("none", "static")}
        images["gold"] = f["gold"]["image"][()]
        rot_hat = f["estimators"]["static"]["rotation"][()]
        d_hat = f["estimators"]["static"]["translation_mm"][()]
        times = f["trajectory"]["spoke_times_s"][()]
        kx = f["trajectory"]["kx"][()]
    worst = 0.0
    for label in ("gold", "none", "static"):
        hdr, acqs = read_ismrmrd(exported / "ismrmrd" / f"{label}.h5")
        enc = hdr.encoding[0]
        assert enc.trajectory.value == "radial"
        assert (enc.reconSpace.matrixSize.x, enc.reconSpace.matrixSize.y) == (64, 64)
        assert enc.reconSpace.fieldOfView_mm.x == 250.0
        assert enc.encodedSpace.matrixSize.x == 128 and hdr.sequenceParameters.TR == [5.0]
        assert len(acqs) == 101 and acqs[0].number_of_samples == 128
        data = np.array([a.data[0] for a in acqs])
        np.testing.assert_allclose(
            data, results[label], rtol=0, atol=1e-6 * np.abs(results[label]).max()
        )
        np.testing.assert_allclose(
            np.array([a.traj[:, 0] for a in acqs]), kx * 250.0 / 64, atol=1e-7
        )
        np.testing.assert_allclose([a.user_float[0] for a in acqs], times)
        assert [a.acquisition_time_stamp for a in acqs[:3]] == [0, 2, 4]
        image = independent_recon(hdr, acqs)
        rel = np.abs(image - images[label]).max() / np.abs(images[label]).max()
        worst = max(worst, rel)
        assert rel < 1e-5, (label, rel)
    # the applied FOV update travels with the data
    _, acqs = read_ismrmrd(exported / "ismrmrd" / "static.h5")
    np.testing.assert_allclose([a.read_dir for a in acqs], rot_hat[:, :, 0], atol=1e-6)
    np.testing.assert_allclose([a.slice_dir for a in acqs], rot_hat[:, :, 2], atol=1e-6)
    np.testing.assert_allclose([a.position for a in acqs], d_hat, atol=1e-5)
    _, gold = read_ismrmrd(exported / "ismrmrd" / "gold.h5")
    np.testing.assert_array_equal([a.phase_dir for a in gold], np.tile([0, 1, 0], (101, 1)))
    print(f"max relative difference, independent ISMRMRD recon vs mrisim: {worst:.2e}")


def test_nifti_images_and_affine(exported):
    with h5py.File(exported / "results.h5", "r") as f:
        image = f["estimators"]["static"]["image"][()]
    mag = nib.load(exported / "nifti" / "static.nii.gz")
    cplx = nib.load(exported / "nifti" / "static_complex.nii.gz")
    assert (exported / "nifti" / "gold.nii.gz").exists()
    assert mag.shape == (64, 64, 1) and cplx.get_data_dtype() == np.complex64
    x_mm, y_mm = pixel_centres_mm(64, 250.0)
    aff = mag.affine
    # voxel (u, v, 0) lies at x of column u and y of row 63 - v (mrisim/geometry/grid.py)
    for i, j in [(0, 0), (31, 32), (63, 5), (10, 60)]:
        u, v = j, 63 - i
        np.testing.assert_allclose(aff @ [u, v, 0, 1], [x_mm[j], y_mm[i], 0, 1], atol=1e-9)
        np.testing.assert_allclose(mag.get_fdata()[u, v, 0], abs(image[i, j]), rtol=1e-6)
        np.testing.assert_allclose(np.asanyarray(cplx.dataobj)[u, v, 0], image[i, j], rtol=1e-6)
    assert int(mag.header["qform_code"]) == 1 and int(mag.header["sform_code"]) == 1
