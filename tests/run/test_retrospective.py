"""The receive chain and the hybrid pass end to end: scenario keys, reacquisition, metrics,
results.h5, the comparison figure, the CLI and sweeps; and the single-coil default unchanged."""

import copy
import csv
import json
from dataclasses import replace

import h5py
import numpy as np
import pytest
import yaml

from mrisim.cli import main
from mrisim.errors import MrisimInputError
from mrisim.experiments.sweep import load_sweep, run_sweep
from mrisim.run.builder import run_scenario
from mrisim.run.metrics import HYBRID_COLUMNS, EstimatorMetrics, metrics_table
from mrisim.scenario import parse_scenario

RECEIVE = {
    "name": "receive",
    "seed": 4,
    "image": {"n": 48, "fov_mm": 250.0},
    "acquisition": {
        "n_spokes": 76,
        "tr_ms": 5.0,
        "ordering": "golden",
        "coils": {"count": 4, "harmonics": 2, "noise_correlation": 0.1},
        "snr": 40.0,
    },
    "motion": [
        {
            "type": "nod",
            "axis": "z",
            "amplitude_deg": 5.0,
            "onset_s": 0.05,
            "duration_s": 0.25,
            "translation_mm": [2.0, -1.0, 0.5],
        }
    ],
    "tracker": {"sigma_mm": 0.1, "sigma_vectors": 0.01},
    "retrospective": {
        "enabled": True,
        "reacquire": {"threshold_deg": 0.5, "threshold_mm": 0.5, "max_spokes": 6},
    },
    "estimators": ["oracle", "none", "static", "ukf"],
}


@pytest.fixture(scope="module")
def receive_run():
    return run_scenario(parse_scenario(copy.deepcopy(RECEIVE)))


def test_coil_arrays_shape_the_kspace_and_every_estimator_gets_a_hybrid(receive_run):
    run = receive_run
    assert run.gold_kspace.shape == (4, 76, 96)
    for label, res in run.estimators.items():
        assert res.acquisition.kspace.shape == (4, 76, 96)
        assert res.hybrid is not None, label
        assert res.hybrid.image.shape == (48, 48)
    assert run.estimators["none"].hybrid.smoother == "generic"
    assert run.estimators["ukf"].hybrid.smoother == "estimator"
    assert run.estimators["oracle"].hybrid.smoother == "estimator"


def test_reacquisition_replaces_the_worst_spokes_at_the_end(receive_run):
    run = receive_run
    none = run.estimators["none"].hybrid
    assert none.reacquired.size == 6  # no correction: far more than 6 spokes are over
    assert none.added_scan_time_s == pytest.approx(6 * 0.005)
    end = run.inputs.spoke_times_s[-1]
    np.testing.assert_allclose(none.spoke_times_s[none.reacquired], end + 0.005 * np.arange(1, 7))
    assert none.reacquisition.kspace.shape == (4, 6, 96)
    assert np.all(np.diff(none.reacquired) > 0)
    # the oracle's FOV was always right: nothing to reacquire
    assert run.estimators["oracle"].hybrid.reacquired.size == 0
    # the tracker went on after the scan
    assert run.inputs.extra_samples and run.inputs.extra_samples[0].t_s > end


def test_oracle_is_the_floor_and_the_hybrid_helps_no_correction(receive_run):
    run = receive_run
    floor = run.noise_floor.nrmse
    oracle = run.estimators["oracle"]
    # the coils stay while the head moves: the oracle is a little above the noise floor
    assert floor <= oracle.nrmse < floor * 1.2
    none = run.estimators["none"]
    assert none.hybrid.nrmse < none.nrmse
    assert none.hybrid.rot_err_deg.mean() < none.rot_err_deg.mean() / 3


def test_metrics_json_results_h5_and_figure(receive_run, tmp_path):
    from mrisim.run.folder import write_run

    out = tmp_path / "out"
    write_run(receive_run, out)
    metrics = json.loads((out / "metrics.json").read_text())
    entry = metrics["estimators"]["static"]
    assert {"nrmse", "ssim", "rot_err_deg", "trans_err_mm", "step_ms", "hybrid"} == set(entry)
    hybrid = entry["hybrid"]
    assert isinstance(hybrid["nrmse"], float) and isinstance(hybrid["ssim"], float)
    assert set(hybrid["through_plane_residual"]) == {"mean_deg", "max_deg", "mean_mm", "max_mm"}
    assert metrics["noise"]["coils"] == 4 and metrics["noise"]["snr"] == 40.0
    assert metrics["noise_floor"]["nrmse"] == receive_run.noise_floor.nrmse
    back = EstimatorMetrics.from_json(entry)
    assert back.to_json() == entry
    assert set(HYBRID_COLUMNS) <= set(back.to_row())
    assert "hyb NRMSE" in metrics_table({"static": back})
    with h5py.File(out / "results.h5") as f:
        # with coils, no k-space unless the scenario asks for it (output.coil_kspace)
        assert not f.attrs["kspace_stored"]
        assert "kspace" not in f["gold"] and "kspace" not in f["estimators/none"]
        assert not {"reacquired_kspace", "kx", "ky", "weights"} & set(f["estimators/none/hybrid"])
        assert f["estimators/none/hybrid/residual_in_plane_rad"].shape == (76,)
    info = replace(receive_run.inputs.info, coil_kspace=True)
    asked = replace(receive_run, inputs=replace(receive_run.inputs, info=info))
    write_run(asked, tmp_path / "asked")
    with h5py.File(tmp_path / "asked" / "results.h5") as f:
        assert f.attrs["kspace_stored"]
        np.testing.assert_array_equal(f["gold/kspace"][()], receive_run.gold_kspace)
        np.testing.assert_array_equal(
            f["estimators/none/kspace"][()], receive_run.estimators["none"].acquisition.kspace
        )
        np.testing.assert_array_equal(
            f["estimators/none/hybrid/kx"][()], receive_run.estimators["none"].hybrid.kx
        )
        assert f["receive/maps"].shape == (4, 48, 48)
        assert f["receive"].attrs["combination"] == "sense"
        assert f["receive/noise_floor"].attrs["nrmse"] == receive_run.noise_floor.nrmse
        g = f["estimators/none/hybrid"]
        assert g["image"].shape == (48, 48)
        assert g["reacquired"].shape == (6,)
        assert g["reacquired_kspace"].shape == (4, 6, 96)
        assert g.attrs["smoother"] == "generic"
        assert g["correction_factor"].shape == (76,)
    assert (out / "comparison.png").stat().st_size > 0


def test_rss_combination_and_generic_smoother_for_all():
    data = copy.deepcopy(RECEIVE)
    data["recon"] = {"coil_combination": "rss"}
    data["retrospective"] = {"enabled": True, "smoother": "generic"}
    data["estimators"] = ["oracle", "ukf"]
    run = run_scenario(parse_scenario(data))
    assert np.isrealobj(run.gold_image) and run.gold_image.min() >= 0
    assert run.estimators["ukf"].hybrid.smoother == "generic"
    assert run.estimators["ukf"].hybrid.reacquired.size == 0


def test_true_poses_bound_the_pass():
    data = copy.deepcopy(RECEIVE)
    data["retrospective"] = {"enabled": True, "smoother": "truth"}
    data["estimators"] = ["none", "static"]
    run = run_scenario(parse_scenario(data))
    for res in run.estimators.values():
        assert res.hybrid.smoother == "truth" and res.hybrid.rot_err_deg.max() < 1e-9


def test_default_receive_chain_and_retrospective_leave_the_prospective_run_unchanged():
    from conftest import SMALL

    plain = run_scenario(parse_scenario(copy.deepcopy(SMALL)))
    data = copy.deepcopy(SMALL)
    data["acquisition"]["coils"] = {"count": 1, "model": "uniform"}
    data["retrospective"] = {"enabled": True}
    # with a retrospective pass the reconstruction defaults to cg; asked for, the adjoint
    assert parse_scenario(copy.deepcopy(data)).recon.method == "cg"
    data["recon"] = {"method": "adjoint"}
    hybrid = run_scenario(parse_scenario(data))
    for label, res in plain.estimators.items():
        other = hybrid.estimators[label]
        np.testing.assert_array_equal(res.image, other.image)
        assert res.nrmse == other.nrmse and res.ssim == other.ssim
        assert res.hybrid is None and other.hybrid is not None
    assert "hybrid" not in plain.metrics_json()["estimators"]["static"]


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (lambda a, r: a.update(noise_sigma=1.0), "give noise_sigma or snr, not both"),
        (lambda a, r: a.update(snr=-3), "acquisition.snr"),
        (lambda a, r: a["coils"].update(model="uniform"), "count must be 1"),
        (lambda a, r: a["coils"].update(fit_radius_mm=200.0), "must be below radius_mm"),
        (lambda a, r: a["coils"].update(noise_correlation=1.0), "noise_correlation"),
        (lambda a, r: a.update(noise_pairing="shared"), "noise_pairing"),
        (lambda a, r: r.update(enabled=False), "reacquire needs enabled: true"),
        (lambda a, r: r["reacquire"].update(threshold_deg=None, threshold_mm=None), "threshold"),
        (lambda a, r: r.update(smoother="kalman"), "retrospective.smoother"),
        (lambda a, r: r.update(generic_half_window_ms=-1), "generic_half_window_ms"),
    ],
)
def test_bad_receive_keys_are_one_line(change, expected):
    data = copy.deepcopy(RECEIVE)
    change(data["acquisition"], data["retrospective"])
    with pytest.raises(MrisimInputError) as info:
        parse_scenario(data, source="r.yaml")
    message = str(info.value)
    assert "\n" not in message and expected in message and message.startswith("r.yaml")


def test_cli_run_and_a_seed_sweep_with_hybrid_columns(tmp_path, capsys):
    data = copy.deepcopy(RECEIVE)
    data["image"]["n"] = 32
    data["acquisition"]["n_spokes"] = 51
    data["estimators"] = ["oracle", "static"]
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(data))
    assert (
        main(["run", str(tmp_path / "base.yaml"), "--out", str(tmp_path / "r"), "--no-progress"])
        == 0
    )
    printed = capsys.readouterr().out
    assert "hyb NRMSE" in printed and "noise floor" in printed
    spec = {"name": "s", "scenario": "base.yaml", "output": "t.csv", "grid": {"seed": [0, 1]}}
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(spec))
    outcome = run_sweep(load_sweep(tmp_path / "sweep.yaml"), workers=1, progress=False)
    out, n_run = outcome.path, outcome.n_run
    rows = list(csv.DictReader(out.open()))
    assert n_run == 2 and len(rows) == 4
    assert {"hybrid_nrmse", "hybrid_ssim", "noise_floor_nrmse"} <= set(rows[0])
    assert all(float(r["hybrid_nrmse"]) > 0 for r in rows)
