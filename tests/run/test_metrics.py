import numpy as np
from scipy.spatial.transform import Rotation

from mrisim.run.metrics import nrmse, pose_errors, ssim, step_time_summary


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
