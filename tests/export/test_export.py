"""Single-coil, planar ISMRMRD and NIfTI exports, read back with the ismrmrd package and nibabel.

The ISMRMRD data are reconstructed here from the file alone (its own
trajectory, header FOV and matrix) with finufft and a ramp density written
from docs/conventions.md, not with mrisim's Reconstructor, and compared with
mrisim's image; the NIfTI affine is checked against docs/conventions.md's
pixel centres, the geometry against the FOV the planar model applies (the
in-plane part of each estimate) mapped to LPS by hand.
"""

from __future__ import annotations

import copy

import finufft
import h5py
import nibabel as nib
import numpy as np
import pytest
import yaml
from conftest import SMALL
from mrd_reader import FLIP_XY, read_mrd

from mrisim.cli import main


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
    names = sorted(p.relative_to(exported).as_posix() for p in exported.glob("ismrmrd/**/*.h5"))
    assert names == [
        "ismrmrd/estimators/none.h5",
        "ismrmrd/estimators/oracle.h5",
        "ismrmrd/estimators/static.h5",
        "ismrmrd/gold.h5",
    ]
    with h5py.File(exported / "results.h5", "r") as f:
        results = {k: f["estimators"][k]["kspace"][()] for k in ("none", "static")}
        results["gold"] = f["gold"]["kspace"][()]
        images = {k: f["estimators"][k]["image"][()] for k in ("none", "static")}
        images["gold"] = f["gold"]["image"][()]
        rot_hat = f["estimators"]["static"]["rotation"][()]
        d_hat = f["estimators"]["static"]["translation_mm"][()]
        times = f["trajectory"]["spoke_times_s"][()]
        kx = f["trajectory"]["kx"][()]
    files = {
        "gold": exported / "ismrmrd" / "gold.h5",
        **{k: exported / "ismrmrd" / "estimators" / f"{k}.h5" for k in ("none", "static")},
    }
    mrds = {label: read_mrd(path) for label, path in files.items()}
    worst = 0.0
    for label, mrd in mrds.items():
        hdr, acqs = mrd.header, mrd.spokes
        assert mrd.noise == [] and mrd.maps is None  # one noise-free uniform coil
        enc = hdr.encoding[0]
        assert enc.trajectory.value == "radial"
        assert (enc.reconSpace.matrixSize.x, enc.reconSpace.matrixSize.y) == (64, 64)
        assert enc.reconSpace.fieldOfView_mm.x == 250.0
        # a planar 2D object has no slab: the pixel size stands in for its thickness
        assert enc.reconSpace.fieldOfView_mm.z == pytest.approx(250.0 / 64)
        assert enc.encodedSpace.matrixSize.x == 128 and hdr.sequenceParameters.TR == [5.0]
        assert hdr.acquisitionSystemInformation.receiverChannels == 1
        assert hdr.measurementInformation.patientPosition.value == "HFS"
        assert mrd.user_string("estimator") == label
        assert len(acqs) == 101 and acqs[0].number_of_samples == 128
        assert [a.active_channels for a in acqs[:2]] == [1, 1]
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
    # The FOV the planar model applied travels with the data: the estimate's in-plane
    # rotation theta and shift (dx, dy, 0), in LPS: (-x, -y, z).
    acqs = mrds["static"].spokes
    theta = np.arctan2(rot_hat[:, 1, 0], rot_hat[:, 0, 0])
    c, s = np.cos(theta), np.sin(theta)
    zero, one = np.zeros_like(c), np.ones_like(c)
    np.testing.assert_allclose([a.read_dir for a in acqs], np.c_[-c, -s, zero], atol=1e-6)
    np.testing.assert_allclose([a.phase_dir for a in acqs], np.c_[s, -c, zero], atol=1e-6)
    np.testing.assert_allclose([a.slice_dir for a in acqs], np.c_[zero, zero, one], atol=1e-6)
    np.testing.assert_allclose(
        [a.position for a in acqs], np.c_[-d_hat[:, 0], -d_hat[:, 1], zero], atol=1e-5
    )
    gold = mrds["gold"].spokes
    np.testing.assert_array_equal([a.read_dir for a in gold], np.tile(FLIP_XY[0], (101, 1)))
    np.testing.assert_array_equal([a.phase_dir for a in gold], np.tile(FLIP_XY[1], (101, 1)))
    print(f"max relative difference, independent ISMRMRD recon vs mrisim: {worst:.2e}")


def test_nifti_images_and_affine(exported):
    with h5py.File(exported / "results.h5", "r") as f:
        image = f["estimators"]["static"]["image"][()]
    folder = exported / "nifti" / "estimators" / "static"
    mag = nib.load(folder / "magnitude.nii.gz")
    cplx = nib.load(folder / "complex.nii.gz")
    assert (exported / "nifti" / "gold" / "magnitude.nii.gz").exists()
    assert mag.shape == (64, 64, 1) and cplx.get_data_dtype() == np.complex64
    d = 250.0 / 64
    aff = mag.affine
    # voxel (u, v, 0) lies at x of column u and y of row 63 - v (docs/conventions.md)
    for i, j in [(0, 0), (31, 32), (63, 5), (10, 60)]:
        u, v = j, 63 - i
        x, y = (j - 32) * d, (32 - 1 - i) * d
        np.testing.assert_allclose(aff @ [u, v, 0, 1], [x, y, 0, 1], atol=1e-9)
        np.testing.assert_allclose(mag.get_fdata()[u, v, 0], abs(image[i, j]), rtol=1e-6)
        np.testing.assert_allclose(np.asanyarray(cplx.dataobj)[u, v, 0], image[i, j], rtol=1e-6)
    assert int(mag.header["qform_code"]) == 1 and int(mag.header["sform_code"]) == 1
    assert nib.aff2axcodes(aff) == ("R", "A", "S")
