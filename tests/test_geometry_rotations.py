"""rot6d (first two rows), TCP vectors, quaternions (wxyz) and the rigid-transform / intrinsics checks."""

import warnings

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from lerobot_lidea.geometry.rotations import (
    matrix_to_quat_wxyz,
    matrix_to_rot6d,
    pose_to_tcp_vector,
    quat_wxyz_to_matrix,
    rot6d_to_matrix,
    tcp_vector_to_pose,
)
from lerobot_lidea.geometry.validation import check_intrinsics, check_rigid_transform


def test_rot6d_is_the_first_two_rows():
    R = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    np.testing.assert_array_equal(matrix_to_rot6d(R), np.concatenate([R[0], R[1]]))


@pytest.mark.parametrize("backend", [np.asarray, torch.as_tensor])
def test_rot6d_round_trip_batched(backend):
    R = Rotation.random(12, random_state=0).as_matrix().reshape(3, 4, 3, 3)
    out = rot6d_to_matrix(matrix_to_rot6d(backend(R)))
    assert type(out) is type(backend(R)) and tuple(out.shape) == (3, 4, 3, 3)
    np.testing.assert_allclose(np.asarray(out), R, atol=1e-12)


def test_rot6d_to_matrix_orthonormalises_a_noisy_6d_vector():
    noisy = matrix_to_rot6d(Rotation.random(50, random_state=1).as_matrix()) + np.random.default_rng(
        1
    ).normal(0, 0.1, (50, 6))
    R = rot6d_to_matrix(noisy)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    # Gram-Schmidt keeps the direction of the first row.
    first = noisy[:, :3] / np.linalg.norm(noisy[:, :3], axis=1, keepdims=True)
    np.testing.assert_allclose(R[:, 0], first, atol=1e-12)


@pytest.mark.parametrize("backend", [np.asarray, torch.as_tensor])
def test_rot6d_to_matrix_rows_are_the_gram_schmidt_of_the_two_6d_rows(backend):
    noisy = np.random.default_rng(5).normal(0, 1, (200, 6))
    # independent Gram-Schmidt: QR of the two rows as columns, signs fixed so that R's diagonal is positive
    Q, upper = np.linalg.qr(np.stack([noisy[:, :3], noisy[:, 3:]], axis=-1))
    Q = Q * np.sign(np.diagonal(upper, axis1=-2, axis2=-1))[:, None, :]
    R = np.asarray(rot6d_to_matrix(backend(noisy)))
    np.testing.assert_allclose(R[:, :2], np.swapaxes(Q, -1, -2), atol=1e-12)
    np.testing.assert_allclose(R[:, 2], np.cross(Q[..., 0], Q[..., 1]), atol=1e-12)


def test_rot6d_numpy_keeps_the_dtype_and_takes_read_only_arrays():
    R = np.broadcast_to(Rotation.random(random_state=6).as_matrix().astype(np.float32), (4, 3, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. torch's warning on a non-writable NumPy array
        rot6d = matrix_to_rot6d(R)
        back = rot6d_to_matrix(rot6d)
    assert isinstance(back, np.ndarray) and rot6d.dtype == back.dtype == np.float32
    np.testing.assert_allclose(back, R, atol=1e-6)
    with pytest.raises(ValueError, match=r"rot6d must have shape \(\.\.\., 6\), got \(5,\)"):
        rot6d_to_matrix(np.zeros(5))
    with pytest.raises(ValueError, match=r"R must have shape \(\.\.\., 3, 3\), got \(3, 4\)"):
        matrix_to_rot6d(np.zeros((3, 4)))


def test_rot6d_to_matrix_is_differentiable_in_torch():
    rot6d = torch.randn(4, 6, dtype=torch.float64, requires_grad=True)
    rot6d_to_matrix(rot6d).sum().backward()
    assert rot6d.grad is not None and torch.isfinite(rot6d.grad).all()


@pytest.mark.parametrize("backend", [np.asarray, torch.as_tensor])
def test_tcp_vector_round_trip(backend):
    T = np.tile(np.eye(4), (5, 1, 1))
    T[:, :3, :3] = Rotation.random(5, random_state=2).as_matrix()
    T[:, :3, 3] = np.random.default_rng(2).uniform(-1, 1, (5, 3))
    width = np.linspace(0.0, 0.085, 5)
    vector = pose_to_tcp_vector(backend(T), backend(width))
    assert tuple(vector.shape) == (5, 10)
    np.testing.assert_allclose(np.asarray(vector[:, :3]), T[:, :3, 3])
    np.testing.assert_allclose(np.asarray(vector[:, 9]), width)
    T_back, width_back = tcp_vector_to_pose(vector)
    np.testing.assert_allclose(np.asarray(T_back), T, atol=1e-12)
    np.testing.assert_allclose(np.asarray(width_back), width)
    with pytest.raises(ValueError, match=r"tcp_vector must have shape \(\.\.\., 10\)"):
        tcp_vector_to_pose(backend(np.zeros(9)))


def test_quaternion_helpers_are_scalar_first():
    R = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    np.testing.assert_allclose(matrix_to_quat_wxyz(R), [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)
    quats = Rotation.random(6, random_state=3).as_quat(scalar_first=True)
    np.testing.assert_allclose(
        quat_wxyz_to_matrix(quats), Rotation.from_quat(quats, scalar_first=True).as_matrix(), atol=1e-12
    )
    assert (matrix_to_quat_wxyz(quat_wxyz_to_matrix(quats))[:, 0] >= 0).all()


def test_check_rigid_transform_accepts_flat_and_rejects_non_rigid():
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=4).as_matrix()
    np.testing.assert_allclose(check_rigid_transform(T.reshape(-1).astype(np.float32), "T"), T, atol=1e-6)
    bad_last_row = T.copy()
    bad_last_row[3, 0] = 0.5
    with pytest.raises(ValueError, match="extr last row must be"):
        check_rigid_transform(bad_last_row, "extr")
    with pytest.raises(ValueError, match="extr must be finite"):
        check_rigid_transform(np.full((4, 4), np.nan), "extr")
    with pytest.raises(ValueError, match="det"):
        check_rigid_transform(np.diag([-1.0, 1.0, 1.0, 1.0]), "extr")


def test_check_intrinsics():
    K = np.array([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]])
    np.testing.assert_array_equal(check_intrinsics(K.reshape(-1), "K"), K)
    with pytest.raises(ValueError, match="intr must have the form"):
        check_intrinsics(np.array([[600.0, 0, 320], [0, 600, 240], [0, 1, 1]]), "intr")
    with pytest.raises(ValueError, match=r"intr must be 3x3 pinhole intrinsics .* got shape \(8,\)"):
        check_intrinsics(np.ones(8), "intr")
