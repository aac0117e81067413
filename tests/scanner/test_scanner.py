"""The Scanner's one recording against a spoke-by-spoke reference, and the hybrid pass's
reacquisition through that same recording."""

import copy

import numpy as np
import pytest
import yaml

from mrisim.geometry.pose import Pose
from mrisim.phantom.files import load_phantom
from mrisim.run.builder import prepare, run_scenario
from mrisim.scanner.prospective import EstimatorFailed, ProspectiveScan
from mrisim.scanner.receive import ReceiveChain
from mrisim.scanner.scanner import Scanner
from mrisim.scanner.spoke_physics import PlanarPhysics
from mrisim.scanner.trajectory import RadialTrajectory
from mrisim.scenario import parse_scenario

SMALL = {
    "name": "scanner",
    "seed": 5,
    "image": {"n": 32, "fov_mm": 250.0},
    "acquisition": {"n_spokes": 40, "tr_ms": 5.0, "ordering": "golden"},
    "motion": [
        {
            "type": "nod",
            "axis": "z",
            "amplitude_deg": 6.0,
            "onset_s": 0.02,
            "duration_s": 0.15,
            "translation_mm": [2.0, -1.5, 0.5],
        }
    ],
    "tracker": {"sigma_mm": 0.1, "sigma_vectors": 0.01, "latency_ms": 12.0},
    "estimators": ["static", "kalman_cv", "none"],
}
COILS = {"count": 3, "harmonics": 1}


def _scenario(*, coils=None, reacquire=False):
    data = copy.deepcopy(SMALL)
    if coils is not None:
        data["acquisition"]["coils"] = coils
    if reacquire:
        data["retrospective"] = {
            "enabled": True,
            "reacquire": {"threshold_deg": 0.3, "threshold_mm": 0.3, "max_spokes": 5},
        }
    return parse_scenario(data)


def _rot2(angle_rad):
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s], [s, c]])


def _planar_spoke(phantom, k_nom, true_pose, est_pose):
    """docs/conventions.md, planar model: exp(-i 2 pi (R_hat k).(d - d_hat)) M(R^T R_hat k)."""
    theta, theta_hat = true_pose.in_plane_angle_rad, est_pose.in_plane_angle_rad
    k_obj = _rot2(theta).T @ (_rot2(theta_hat) @ k_nom)
    residual = true_pose.translation_mm[:2] - est_pose.translation_mm[:2]
    phase = np.exp(-2j * np.pi * (residual @ (_rot2(theta_hat) @ k_nom)))
    return phase * phantom.kspace(k_obj[0], k_obj[1])


def _coil_spokes(coils, physics, k_nom, true_pose, est_pose):
    """Each coil: sum_j a_j exp(i 2 pi f_j . d_fov) s(k - R_fov^T f_j), one frequency at a time."""
    r_fov, d_fov = physics.fov_frame(est_pose)
    k3 = np.vstack([k_nom, np.zeros((1, k_nom.shape[1]))])
    out = np.zeros((coils.n_coils, k_nom.shape[1]), dtype=np.complex128)
    for j, f in enumerate(coils.frequencies_per_mm):
        s = physics.signal(k3 - (r_fov.T @ f)[:, None], true_pose, est_pose)
        out += coils.coefficients[:, j, None] * np.exp(2j * np.pi * f @ d_fov) * s
    return out


def _replayed_poses(estimator, setup, samples, times_s):
    """The feeding rule by hand: every sample arrived by t (1e-9 s tolerance), then predict(t)."""
    estimator.reset(setup)
    poses, fed = [], 0
    for t in times_s:
        while fed < len(samples) and samples[fed].arrival_s <= t + 1e-9:
            estimator.update(samples[fed])
            fed += 1
        poses.append(estimator.predict(float(t)))
    return poses


def test_radial_scanner_has_the_trajectory_spokes_one_tr_apart():
    traj = RadialTrajectory(n_spokes=7, n=16, fov_mm=200.0, oversampling=2, ordering="golden")
    physics = PlanarPhysics(load_phantom("acr_slice1"))
    scanner = Scanner.radial(traj, physics, tr_ms=4.0, receive=ReceiveChain())
    kx, ky = traj.kspace_nominal()
    np.testing.assert_array_equal(scanner.kx, kx)
    np.testing.assert_array_equal(scanner.ky, ky)
    np.testing.assert_array_equal(scanner.spoke_times_s, np.arange(7) * 4.0 / 1e3)
    assert scanner.tr_s == 0.004 and scanner.n_spokes == 7


@pytest.mark.parametrize("coils", [None, COILS])
def test_record_is_the_feed_poses_and_the_spoke_formula_spoke_by_spoke(coils):
    prep = prepare(_scenario(coils=coils))
    scanner = prep.scanner
    for entry in prep.estimators:
        scan = ProspectiveScan(entry.build(), prep.setup, prep.all_samples, label=entry.label)
        acq = scanner.record(scan, prep.true_rotations, prep.true_translations_mm)
        poses = _replayed_poses(entry.build(), prep.setup, prep.all_samples, prep.spoke_times_s)
        expected_shape = (40, 64) if coils is None else (3, 40, 64)
        assert acq.kspace.shape == expected_shape
        for s, pose in enumerate(poses):
            np.testing.assert_array_equal(acq.rotation_hat[s], pose.rotation)
            np.testing.assert_array_equal(acq.translation_hat_mm[s], pose.translation_mm)
            true_pose = Pose(prep.true_rotations[s], prep.true_translations_mm[s])
            k_nom = np.stack([prep.kx[s], prep.ky[s]])
            spoke = acq.kspace[..., s, :]
            if coils is None:
                # exactly the signal model's spoke, and the formula of docs/conventions.md
                np.testing.assert_array_equal(spoke, prep.physics.signal(k_nom, true_pose, pose))
                ref = _planar_spoke(prep.phantom, k_nom, true_pose, pose)
            else:
                ref = _coil_spokes(scanner.receive.coils, prep.physics, k_nom, true_pose, pose)
            np.testing.assert_allclose(spoke, ref, rtol=0, atol=1e-10 * np.abs(ref).max())


def test_the_oracle_records_the_gold_standard_bit_for_bit():
    data = copy.deepcopy(SMALL)
    data["estimators"] = ["oracle"]
    run = run_scenario(parse_scenario(data))
    np.testing.assert_array_equal(run.estimators["oracle"].acquisition.kspace, run.gold_kspace)


def test_hybrid_reacquisition_records_through_the_one_method(monkeypatch):
    calls = []
    original = Scanner.record

    def spy(self, scan, true_rotations, true_translations_mm, *, spokes=None, times_s=None):
        result = original(
            self, scan, true_rotations, true_translations_mm, spokes=spokes, times_s=times_s
        )
        calls.append((scan.label, None if spokes is None else np.asarray(spokes), result))
        return result

    monkeypatch.setattr(Scanner, "record", spy)
    run = run_scenario(_scenario(coils=COILS, reacquire=True))
    prep = run.inputs
    by_label = {}
    for label, spokes, result in calls:
        by_label.setdefault(label, []).append((spokes, result))
    reacquired_any = False
    for label, res in run.estimators.items():
        hybrid = res.hybrid
        (first_spokes, first), *rest = by_label[label]
        assert first_spokes is None and first.kspace.shape == (3, 40, 64)
        np.testing.assert_array_equal(first.rotation_hat, res.acquisition.rotation_hat)
        if hybrid.reacquired.size == 0:
            assert rest == [] and hybrid.reacquisition is None
            continue
        reacquired_any = True
        [(spokes, again)] = rest
        np.testing.assert_array_equal(spokes, hybrid.reacquired)
        assert again is hybrid.reacquisition
        # the reacquired spokes, one TR apart after the last, by the same spoke-by-spoke formula
        times = hybrid.spoke_times_s[hybrid.reacquired]
        np.testing.assert_allclose(
            times, prep.spoke_times_s[-1] + 0.005 * np.arange(1, spokes.size + 1), rtol=1e-15
        )
        true_r, true_d = prep.motion.rotations_translations(times)
        for i, s in enumerate(spokes):
            pose = Pose(again.rotation_hat[i], again.translation_hat_mm[i])
            k_nom = np.stack([prep.kx[s], prep.ky[s]])
            ref = _coil_spokes(
                prep.receive.coils, prep.physics, k_nom, Pose(true_r[i], true_d[i]), pose
            )
            np.testing.assert_allclose(
                again.kspace[:, i], ref, rtol=0, atol=1e-10 * np.abs(ref).max()
            )
    assert reacquired_any
    assert set(by_label) == set(run.estimators)


class _FailsLate:
    """Predicts the identity for its first ``n_ok`` spokes, then raises."""

    def __init__(self, n_ok):
        self.n_ok, self.calls = n_ok, 0

    def reset(self, setup):
        self.calls = 0

    def update(self, sample):
        pass

    def predict(self, t_s):
        self.calls += 1
        if self.calls > self.n_ok:
            raise ValueError("late")
        return Pose.identity()


def test_spokes_recorded_again_count_on_from_the_scan():
    prep = prepare(_scenario())
    scan = ProspectiveScan(_FailsLate(41), prep.setup, prep.samples, label="late")
    prep.scanner.record(scan, prep.true_rotations, prep.true_translations_mm)
    t_end = prep.spoke_times_s[-1]
    times = t_end + 0.005 * np.arange(1, 3)
    true_r, true_d = prep.motion.rotations_translations(times)
    with pytest.raises(EstimatorFailed, match="failed at spoke 41 in predict: ValueError: late"):
        prep.scanner.record(scan, true_r, true_d, spokes=[3, 7], times_s=times)


def _per_spoke_recording(scanner, poses, true_rotations, true_translations_mm):
    """The prospective loop's recording one spoke at a time (the loop before batching)."""
    spokes = []
    for s, pose in enumerate(poses):
        true_pose = Pose(true_rotations[s], true_translations_mm[s])
        k_nom = np.stack([scanner.kx[s], scanner.ky[s]])
        spokes.append(scanner.receive.signal(scanner.physics, k_nom, true_pose, pose))
    return np.stack(spokes, axis=-2)


SLICE = {"phantom": "acr", "acquisition": {"physics": "slice", "slice_position": "slice1"}}


@pytest.mark.parametrize(
    ("physics", "coils"),
    [("planar", None), ("planar", COILS), ("slice", None), ("slice", COILS)],
)
def test_batched_recording_is_the_per_spoke_recording_bit_for_bit(physics, coils, monkeypatch):
    data = copy.deepcopy(SMALL)
    data["image"]["n"] = 16
    data["acquisition"]["n_spokes"] = 24
    data["estimators"] = ["oracle", "static", "none"]
    if physics == "slice":
        data["phantom"] = SLICE["phantom"]
        data["acquisition"].update(SLICE["acquisition"])
        # a through-plane nod as well, so that the slabs of a moving head differ spoke by spoke
        data["motion"].append(
            {"type": "nod", "amplitude_deg": 3.0, "onset_s": 0.05, "duration_s": 0.05}
        )
    if coils is not None:
        data["acquisition"]["coils"] = coils
    prep = prepare(parse_scenario(data))
    # batches of 7 spokes: several batches per recording, the last one shorter
    chain = prep.scanner.receive
    n_freq = 1 if chain.coils is None else chain.coils.frequencies_per_mm.shape[0]
    monkeypatch.setattr("mrisim.scanner.receive.POINTS_PER_BATCH", 7 * n_freq * prep.kx.shape[1])
    for entry in prep.estimators:
        scan = ProspectiveScan(entry.build(), prep.setup, prep.all_samples, label=entry.label)
        acq = prep.scanner.record(scan, prep.true_rotations, prep.true_translations_mm)
        poses = [Pose(r, d) for r, d in zip(acq.rotation_hat, acq.translation_hat_mm, strict=True)]
        ref = _per_spoke_recording(
            prep.scanner, poses, prep.true_rotations, prep.true_translations_mm
        )
        assert acq.kspace.shape == ref.shape and np.abs(ref).max() > 0
        np.testing.assert_array_equal(acq.kspace, ref)


@pytest.mark.parametrize("physics", ["slice", "planar"])
def test_the_oracle_records_the_voxel_brain_gold_standard_bit_for_bit(
    physics, tmp_path, monkeypatch
):
    """A NUFFT over voxels depends on the batch it is handed (it is exact only to its
    tolerance): the gold standard is recorded in the oracle's batches, so it is the
    oracle's acquisition bit for bit, and the oracle scores exactly 0."""
    brain = {"dimensions": 3, "kind": "mni152", "slices": {"slice1": 18.0}}
    brain["crop_mm"] = [[-40.0, 40.0], [-50.0, 30.0], [8.0, 28.0]]
    (tmp_path / "brain.yaml").write_text(yaml.safe_dump(brain))
    data = copy.deepcopy(SMALL)
    data["phantom"] = "brain.yaml"
    data["image"] = {"n": 32, "fov_mm": 120.0}
    data["acquisition"].update({"n_spokes": 24, "physics": physics, "slice_position": "slice1"})
    data["estimators"] = ["oracle", "none"]
    monkeypatch.setattr("mrisim.scanner.receive.POINTS_PER_BATCH", 7 * 2 * 32)  # 7 spokes
    run = run_scenario(parse_scenario(data, source="s.yaml", base_dir=tmp_path))
    assert run.estimators["oracle"].nrmse == 0.0
    np.testing.assert_array_equal(run.estimators["oracle"].acquisition.kspace, run.gold_kspace)
    assert run.estimators["none"].nrmse > 0.01
