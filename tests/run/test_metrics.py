import re

import numpy as np
from scipy.spatial.transform import Rotation

from mrisim.run.metrics import EstimatorMetrics, nrmse, pose_errors, ssim, step_time_summary


def test_nrmse_by_hand():
    gold = np.array([3.0 + 4.0j, 0.0])  # norm 5
    image = np.array([3.0 + 4.0j, 1.0j])  # error norm 1
    assert nrmse(image, gold) == 0.2
    assert nrmse(gold, gold) == 0.0


def test_ssim_of_identical_images_is_one():
    img = np.random.default_rng(0).random((32, 32))
    assert np.isclose(ssim(img, img), 1.0)


def test_pose_errors_by_hand():
    r_true = Rotation.from_euler("z", [[10], [0]], degrees=True).as_matrix()
    r_hat = Rotation.from_euler("z", [[7], [0]], degrees=True).as_matrix()
    d_true = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])
    d_hat = np.zeros((2, 3))
    rot_err, trans_err = pose_errors(r_hat, d_hat, r_true, d_true)
    assert np.allclose(rot_err, [3.0, 0.0], atol=1e-6)
    assert np.allclose(trans_err, [5.0, 0.0])


def test_step_time_summary():
    s = step_time_summary(np.arange(1, 101))
    assert s["median"] == 50.5 and np.isclose(s["p95"], 95.05)


def _table_record(*, nrmse: float, rot_deg: float, trans_mm: float) -> EstimatorMetrics:
    return EstimatorMetrics.from_run(
        nrmse=nrmse,
        ssim=0.5,
        rot_err_deg=[rot_deg],
        trans_err_mm=[trans_mm],
        step_ms=[0.25],
    )


def test_the_run_table_keeps_its_columns_at_any_magnitude():
    from mrisim.run.metrics import metrics_table

    static = _table_record(nrmse=0.1234, rot_deg=0.5, trans_mm=0.25)
    # the ordinary table is as it always was
    assert metrics_table({"static": static}).splitlines() == [
        "estimator          NRMSE    SSIM   rot deg  trans mm   step ms",
        "static            0.1234  0.5000    0.5000    0.2500     0.250",
    ]
    records = {
        "static": static,
        "diverged_estimator_x": _table_record(nrmse=123.4, rot_deg=179.9, trans_mm=3.2e7),
    }
    lines = metrics_table(records).splitlines()
    # every line splits into the same number of cells, and the header's columns end
    # where the cells end (right-aligned), however large the numbers
    assert [len(line.split()) for line in lines[1:]] == [6, 6]
    assert lines[2].split() == [
        "diverged_estimator_x", "123.4000", "0.5000", "179.9000", "3.200e+07", "0.250",
    ]  # fmt: skip
    assert len({len(line) for line in lines}) == 1
    head_ends = [m.end() for m in re.finditer(r"NRMSE|SSIM|deg|mm(?= )|ms$", lines[0])]
    for line in lines[1:]:
        assert [m.end() for m in re.finditer(r"\S+", line)][1:] == head_ends
