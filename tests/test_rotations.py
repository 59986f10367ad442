"""Rotation conversions against an independent implementation (scipy's Rotation)."""
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from m3g_lite import rotations as R


def _axis_angles(rng, n=500):
    """Random rotations plus the hard cases: angle ~0 and angle ~pi."""
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([rng.uniform(0, np.pi, n - 8), [0.0, 1e-9, 1e-5, 1e-3, np.pi - 1e-3, np.pi - 1e-6, np.pi, np.pi]])
    return axes * angles[:, None]


@pytest.fixture
def aa():
    return _axis_angles(np.random.default_rng(0))


def test_axis_angle_to_matrix_matches_scipy(aa):
    np.testing.assert_allclose(R.axis_angle_to_matrix(aa), Rotation.from_rotvec(aa).as_matrix(), atol=1e-12)


def test_matrix_to_axis_angle_matches_scipy(aa):
    mats = Rotation.from_rotvec(aa).as_matrix()
    got = R.matrix_to_axis_angle(mats)
    # Near pi, +axis*pi and -axis*pi are the same rotation: compare as rotations, and as vectors elsewhere.
    np.testing.assert_allclose(R.axis_angle_to_matrix(got), mats, atol=1e-9)
    away_from_pi = np.linalg.norm(aa, axis=1) < np.pi - 1e-2
    np.testing.assert_allclose(got[away_from_pi], Rotation.from_matrix(mats[away_from_pi]).as_rotvec(), atol=1e-9)
    assert np.all(np.linalg.norm(got, axis=1) <= np.pi + 1e-9)


def test_rot6d_is_first_two_rows_and_round_trips(aa):
    mats = Rotation.from_rotvec(aa).as_matrix()
    d6 = R.matrix_to_rot6d(mats)
    np.testing.assert_array_equal(d6, mats[:, :2, :].reshape(-1, 6))  # rows convention (pytorch3d's, as EMAGE)
    np.testing.assert_allclose(R.rot6d_to_matrix(d6), mats, atol=1e-12)
    np.testing.assert_allclose(R.axis_angle_to_matrix(R.rot6d_to_axis_angle(R.axis_angle_to_rot6d(aa))), mats, atol=1e-9)


def test_rot6d_to_matrix_orthonormalises_any_input():
    d6 = np.random.default_rng(1).normal(size=(100, 6))
    m = R.rot6d_to_matrix(d6)
    np.testing.assert_allclose(m @ np.swapaxes(m, -1, -2), np.broadcast_to(np.eye(3), m.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-12)


def test_geodesic_distance_matches_scipy_angle():
    a, b = Rotation.random(200, random_state=3), Rotation.random(200, random_state=4)
    want = (a * b.inv()).magnitude()
    got = R.geodesic_distance(a.as_matrix(), b.as_matrix(), eps=0.0)
    np.testing.assert_allclose(got, want, atol=1e-6)
    same = R.geodesic_distance(a.as_matrix(), a.as_matrix())
    assert same.max() < 1e-3  # only the clamp's eps separates it from 0


def test_torch_matches_numpy_and_keeps_dtype(aa):
    t = torch.tensor(aa, dtype=torch.float32)
    out = R.axis_angle_to_matrix(t)
    assert isinstance(out, torch.Tensor) and out.dtype == torch.float32 and out.shape == (len(aa), 3, 3)
    np.testing.assert_allclose(out.numpy(), R.axis_angle_to_matrix(aa), atol=1e-6)
    assert R.axis_angle_to_rot6d(aa.astype(np.float32)).dtype == np.float32


def test_batched_leading_shapes():
    x = np.random.default_rng(5).normal(size=(4, 7, 55, 3))
    assert R.axis_angle_to_rot6d(x).shape == (4, 7, 55, 6)
    assert R.rot6d_to_matrix(R.axis_angle_to_rot6d(x)).shape == (4, 7, 55, 3, 3)


def test_gradients_are_finite_at_zero_and_through_6d():
    aa = torch.zeros(3, 3, dtype=torch.float64, requires_grad=True)
    R.axis_angle_to_matrix(aa).sum().backward()
    assert torch.isfinite(aa.grad).all()
    d6 = torch.randn(10, 6, dtype=torch.float64, requires_grad=True)
    target = R.axis_angle_to_matrix(torch.randn(10, 3, dtype=torch.float64))
    R.geodesic_distance(R.rot6d_to_matrix(d6), target).mean().backward()
    assert torch.isfinite(d6.grad).all() and d6.grad.abs().sum() > 0


def test_wrong_shapes_are_refused():
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        R.axis_angle_to_matrix(np.zeros((5, 4)))
    with pytest.raises(ValueError, match=r"\(\.\.\., 6\)"):
        R.rot6d_to_matrix(np.zeros((5, 3, 3)))
