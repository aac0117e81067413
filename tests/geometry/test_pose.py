import numpy as np
from scipy.spatial.transform import Rotation

from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import in_plane_angle_rad, project_to_so3, rotation_angle_deg


def test_project_to_so3_recovers_rotation_from_perturbed_matrix():
    rng = np.random.default_rng(0)
    r = Rotation.random(random_state=1).as_matrix()
    noisy = r + 1e-3 * rng.standard_normal((3, 3))
    p = project_to_so3(noisy)
    assert np.allclose(p.T @ p, np.eye(3), atol=1e-12)
    assert np.linalg.det(p) > 0
    # The nearest rotation is closer to the noisy matrix than the truth is.
    assert np.linalg.norm(p - noisy) <= np.linalg.norm(r - noisy) + 1e-15


def test_project_to_so3_fixes_reflection():
    reflection = np.diag([1.0, 1.0, -1.0])
    p = project_to_so3(reflection)
    assert np.isclose(np.linalg.det(p), 1.0)


def test_project_to_so3_nan_gives_identity():
    assert np.array_equal(project_to_so3(np.full((3, 3), np.nan)), np.eye(3))


def test_rotation_angle_and_in_plane_angle_by_hand():
    rz = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    assert np.isclose(rotation_angle_deg(np.eye(3), rz), 30.0)
    assert np.isclose(in_plane_angle_rad(rz), np.radians(30))


def test_state_vector_is_column_major_vec():
    pose = Pose.from_euler_deg([1, 2, 3], [4, 5, 6])
    x = pose.state_vector()
    assert np.allclose(x[:3], pose.rotation[:, 0])  # first column first
    back = Pose.from_state_vector(x)
    assert np.allclose(back.rotation, pose.rotation)
    assert np.allclose(back.translation_mm, [4, 5, 6])
