"""Multi-coil ISMRMRD and slab-true NIfTI of a slice-physics run, read by ismrmrd and nibabel.

A 4-channel, noisy, slice-selective run of the 3D ACR phantom at slice 2
(z0 = 10 mm, 5 mm thick) is exported, and every check reads the files with
the field's readers only (``mrd_reader``: ismrmrd and numpy; nibabel; h5py
for results.h5): the image is reconstructed by SENSE from the file alone (its
data, trajectory, sensitivity-map image and noise scan) with a brute-force
NUDFT, and the geometry of an estimator that always returns one known pose
is checked against numbers computed by hand.
"""

from __future__ import annotations

import h5py
import ismrmrd
import nibabel as nib
import numpy as np
import pytest
import yaml
from mrd_reader import lps_axcode, nudft_adjoint, ramp_weights, read_mrd, sense

from mrisim.cli import main

N, FOV_MM, Z0_MM, THICKNESS_MM = 32, 250.0, 10.0, 5.0

#: The plug-in of the hand-computed case: always R_hat = Rz(90 deg), d_hat = (2, -3, 4) mm.
FIXED_POSE_MODULE = """
import numpy as np
from mrisim.estimators import Pose


class FixedPose:
    def reset(self, setup):
        pass

    def update(self, sample):
        pass

    def predict(self, t_s):
        return Pose(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
                    np.array([2.0, -3.0, 4.0]))
"""

SCENARIO = {
    "name": "multicoil",
    "seed": 5,
    "phantom": "acr",
    "image": {"n": N, "fov_mm": FOV_MM},
    "acquisition": {
        "n_spokes": 24,
        "tr_ms": 5.0,
        "ordering": "golden",
        "slice_position": "slice2",
        "slice_thickness_mm": THICKNESS_MM,
        "coils": {"count": 4, "harmonics": 2, "noise_correlation": 0.3},
        "noise_sigma": 5.0,
    },
    "motion": [
        {
            "type": "nod",
            "axis": "x",
            "amplitude_deg": 3.0,
            "onset_s": 0.02,
            "duration_s": 0.08,
            "translation_mm": [2.0, -1.0, 1.0],
        }
    ],
    "tracker": {"sigma_mm": 0.1, "sigma_vectors": 0.01},
    "estimators": ["static", {"kind": "export_fixed_pose:FixedPose", "name": "fixed"}],
    # results.h5 keeps the coils' k-space only when asked; the test compares the file's with it
    "output": {"coil_kspace": True},
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("multicoil")
    (root / "export_fixed_pose.py").write_text(FIXED_POSE_MODULE)
    path = root / "multicoil.yaml"
    path.write_text(yaml.safe_dump(SCENARIO, sort_keys=False))
    out = root / "out"
    args = ["run", str(path), "--out", str(out), "--no-progress", "--ismrmrd", "--nifti"]
    assert main(args) == 0
    return out


@pytest.fixture(scope="module")
def files(run_dir):
    mrd = run_dir / "ismrmrd"
    return {
        "gold": read_mrd(mrd / "gold.h5"),
        "static": read_mrd(mrd / "estimators" / "static.h5"),
        "fixed": read_mrd(mrd / "estimators" / "fixed.h5"),
    }


@pytest.fixture(scope="module")
def results(run_dir):
    with h5py.File(run_dir / "results.h5", "r") as f:
        return {
            "gold": f["gold/image"][()],
            "static": f["estimators/static/image"][()],
            "fixed": f["estimators/fixed/image"][()],
            "static_kspace": f["estimators/static/kspace"][()],
            "rotation": f["estimators/static/rotation"][()],
            "translation_mm": f["estimators/static/translation_mm"][()],
            "maps": f["receive/maps"][()],
            "correlation": f["receive/noise_correlation"][()],
            "sigma": float(f["receive"].attrs["noise_sigma"]),
        }


def sense_from_file(mrd):
    """The SENSE image from the file alone: data, trajectory, maps image, noise scan."""
    enc = mrd.header.encoding[0]
    n = enc.reconSpace.matrixSize.x
    d_mm = enc.reconSpace.fieldOfView_mm.x / n
    traj = np.array([a.traj for a in mrd.spokes], dtype=np.float64)  # cycles per pixel
    kx, ky = traj[..., 0] / d_mm, traj[..., 1] / d_mm
    data = np.array([a.data for a in mrd.spokes]).astype(np.complex128)  # (spoke, coil, sample)
    w = ramp_weights(kx, ky, len(mrd.spokes))
    coil_images = np.stack(
        [nudft_adjoint(kx, ky, data[:, c, :], w, n, d_mm) for c in range(data.shape[1])]
    )
    return sense(coil_images, mrd.maps, mrd.noise_covariance)


def test_sense_reconstruction_from_the_file_alone_matches_mrisim(files, results):
    worst = 0.0
    for label in ("gold", "static"):
        image = sense_from_file(files[label])
        rel = np.abs(image - results[label]).max() / np.abs(results[label]).max()
        worst = max(worst, rel)
        assert rel < 1e-5, (label, rel)
    print(f"multi-coil SENSE from the ISMRMRD file alone vs mrisim: max relative {worst:.2e}")


def test_noise_scan_maps_and_data_are_the_runs(files, results):
    static = files["static"]
    # the noise scan's sample covariance is the chain's 2 sigma^2 C (E[n n^H], conventions.md)
    expected = 2 * results["sigma"] ** 2 * results["correlation"]
    np.testing.assert_allclose(static.noise_covariance, expected, atol=1e-5 * expected.max())
    assert static.user_double("noise_sigma") == results["sigma"]
    np.testing.assert_allclose(static.maps, results["maps"], atol=1e-6)
    data = np.array([a.data for a in static.spokes])  # (spoke, coil, sample)
    k = results["static_kspace"]  # (coil, spoke, sample)
    np.testing.assert_allclose(data, k.transpose(1, 0, 2), atol=1e-6 * np.abs(k).max())


def test_channels_coil_labels_and_acquisition_order(files):
    for mrd in files.values():
        system = mrd.header.acquisitionSystemInformation
        assert system.receiverChannels == 4
        assert [c.coilNumber for c in system.coilLabel] == [0, 1, 2, 3]
        assert [c.coilName for c in system.coilLabel][1] == "rung 1 at 90.0 deg"
        assert len(mrd.noise) == 8 and len(mrd.spokes) == 24
        for acq in mrd.noise + mrd.spokes:
            assert (acq.active_channels, acq.available_channels) == (4, 4)
            assert acq.channel_mask[0] == 0b1111 and acq.data.shape == (4, 64)
        # noise first, no trajectory; then the spokes with theirs, counted on
        assert [a.scan_counter for a in mrd.noise + mrd.spokes] == list(range(32))
        assert {a.trajectory_dimensions for a in mrd.noise} == {0}
        assert {a.trajectory_dimensions for a in mrd.spokes} == {2}
        assert [a.idx.kspace_encode_step_1 for a in mrd.spokes] == list(range(24))
        assert mrd.spokes[0].is_flag_set(ismrmrd.ACQ_FIRST_IN_SLICE)
        assert mrd.spokes[-1].is_flag_set(ismrmrd.ACQ_LAST_IN_MEASUREMENT)
        assert mrd.maps_image.image_type == ismrmrd.IMTYPE_COMPLEX
        assert mrd.maps_image.data.shape == (4, 1, N, N)


def test_hand_computed_geometry_of_a_known_estimate_at_a_known_slab(files):
    """R_hat = Rz(90 deg), d_hat = (2, -3, 4) mm, slab z0 = 10 mm along the FOV's z.

    Scanner frame (x right, y anterior, z superior): R_hat's columns are
    x -> (0, 1, 0), y -> (-1, 0, 0), z -> (0, 0, 1); the slab centre is
    d_hat + z0 R_hat z = (2, -3, 4) + (0, 0, 10) = (2, -3, 14) mm. In LPS
    (-x, -y, z): position (-2, 3, 14), read_dir (0, -1, 0), phase_dir
    (1, 0, 0), slice_dir (0, 0, 1).
    """
    for acq in files["fixed"].spokes:
        np.testing.assert_allclose(acq.position, [-2.0, 3.0, 14.0], atol=1e-6)
        np.testing.assert_allclose(acq.read_dir, [0.0, -1.0, 0.0], atol=1e-7)
        np.testing.assert_allclose(acq.phase_dir, [1.0, 0.0, 0.0], atol=1e-7)
        np.testing.assert_allclose(acq.slice_dir, [0.0, 0.0, 1.0], atol=1e-7)
    # the gold standard: the reference FOV, the slab at z0 on the isocentre's axis
    gold = files["gold"]
    for acq in gold.noise + gold.spokes:
        np.testing.assert_allclose(acq.position, [0.0, 0.0, 10.0], atol=1e-7)
        np.testing.assert_allclose(acq.read_dir, [-1.0, 0.0, 0.0], atol=1e-7)
        np.testing.assert_allclose(acq.phase_dir, [0.0, -1.0, 0.0], atol=1e-7)
        np.testing.assert_allclose(acq.slice_dir, [0.0, 0.0, 1.0], atol=1e-7)
    for mrd in files.values():
        enc = mrd.header.encoding[0]
        assert enc.encodedSpace.fieldOfView_mm.z == THICKNESS_MM
        assert enc.reconSpace.fieldOfView_mm.z == THICKNESS_MM
        assert mrd.user_double("slab_position_mm") == Z0_MM
        np.testing.assert_allclose(mrd.maps_image.position, [0.0, 0.0, 10.0], atol=1e-7)


def test_slice_physics_geometry_is_the_full_estimate_in_lps(files, results):
    """With slice physics the FOV is the whole estimate: position = L (d_hat + z0 R_hat z)."""
    flip = np.array([-1.0, -1.0, 1.0])
    r, d = results["rotation"], results["translation_mm"]
    spokes = files["static"].spokes
    np.testing.assert_allclose([a.read_dir for a in spokes], r[:, :, 0] * flip, atol=1e-6)
    np.testing.assert_allclose([a.phase_dir for a in spokes], r[:, :, 1] * flip, atol=1e-6)
    np.testing.assert_allclose([a.slice_dir for a in spokes], r[:, :, 2] * flip, atol=1e-6)
    centre = d + Z0_MM * r[:, :, 2]
    np.testing.assert_allclose([a.position for a in spokes], centre * flip, atol=1e-5)
    assert np.ptp(centre, axis=0).max() > 0.5  # the estimate moved the slab


def test_nifti_slab_geometry_and_orientation_agree_with_ismrmrd(run_dir, files, results):
    d = FOV_MM / N
    folders = {
        "gold": run_dir / "nifti" / "gold",
        "static": run_dir / "nifti" / "estimators" / "static",
    }
    gold_acq = files["gold"].spokes[0]
    mrd_codes = tuple(
        lps_axcode(v) for v in (gold_acq.read_dir, gold_acq.phase_dir, gold_acq.slice_dir)
    )
    for label, folder in folders.items():
        mag = nib.load(folder / "magnitude.nii.gz")
        cplx = nib.load(folder / "complex.nii.gz")
        assert mag.header.get_zooms() == pytest.approx((d, d, THICKNESS_MM))
        aff = mag.affine
        np.testing.assert_allclose(aff, mag.get_sform(), atol=0)
        np.testing.assert_allclose(aff, mag.get_qform(), atol=1e-6)
        assert nib.aff2axcodes(aff) == ("R", "A", "S") == mrd_codes
        image = results[label]
        for i, j in [(0, 0), (15, 16), (31, 3)]:
            u, v = j, N - 1 - i
            centre = [(j - N / 2) * d, (N / 2 - 1 - i) * d, Z0_MM, 1.0]
            np.testing.assert_allclose(aff @ [u, v, 0, 1], centre, atol=1e-9)
            np.testing.assert_allclose(np.asanyarray(cplx.dataobj)[u, v, 0], image[i, j], rtol=1e-6)
            np.testing.assert_allclose(mag.get_fdata()[u, v, 0], abs(image[i, j]), rtol=1e-6)


def test_a_noise_free_coil_array_has_its_correlation_as_noise_scan(tmp_path):
    """No thermal noise: the noise scan holds C itself, and the header says sigma = 0."""
    scenario = {
        "name": "noise_free",
        "phantom": "acr_slice1",
        "image": {"n": 16, "fov_mm": FOV_MM},
        "acquisition": {
            "n_spokes": 6,
            "coils": {"count": 3, "harmonics": 1, "noise_correlation": 0.4},
        },
        "estimators": ["none"],
    }
    path = tmp_path / "noise_free.yaml"
    path.write_text(yaml.safe_dump(scenario))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-progress", "--ismrmrd"]) == 0
    with h5py.File(out / "results.h5", "r") as f:
        correlation = f["receive/noise_correlation"][()]
    assert correlation[0, 1] == pytest.approx(0.4)
    mrd = read_mrd(out / "ismrmrd" / "estimators" / "none.h5")
    np.testing.assert_allclose(mrd.noise_covariance, correlation, atol=1e-6)
    assert mrd.user_double("noise_sigma") == 0.0
    assert mrd.header.acquisitionSystemInformation.receiverChannels == 3
