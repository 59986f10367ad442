"""Forward kinematics on m3g_lite's rest skeleton."""
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from m3g_lite import skeleton as S


def test_tables_match_smplx_layout():
    assert len(S.JOINT_NAMES) == len(S.PARENTS) == 55
    assert S.JOINT_NAMES[20] == "left_wrist" and S.JOINT_NAMES[25] == "left_index1" and S.JOINT_NAMES[54] == "right_thumb3"
    assert all(p < j for j, p in enumerate(S.PARENTS))  # parents come first: FK can walk in order
    covered = sorted(j for idx in S.PARTS.values() for j in idx)
    assert covered == sorted(set(range(55)) - {23, 24})  # every joint but the eyes, once
    assert [len(S.PARTS[p]) for p in ("upper", "hands", "lower", "face")] == [13, 30, 9, 1]


def test_rest_skeleton_conventions():
    r = S.REST_JOINTS
    assert r[15, 1] > r[0, 1] > r[7, 1]  # head above pelvis above ankle: y is up
    assert r[16, 0] > 0 > r[17, 0]  # the character's left is +x
    assert r[10, 2] > r[7, 2]  # toes point forward, +z
    height = r[:, 1].max() - r[:, 1].min() + 0.2  # + top of head above the head joint, roughly
    assert 1.5 < height < 1.95


def test_bone_lengths_constant_under_random_poses():
    rng = np.random.default_rng(0)
    poses = rng.normal(0, 0.8, (64, 55, 3))
    trans = rng.normal(0, 1.0, (64, 3))
    joints = S.forward_kinematics(poses, trans)
    lengths = S.bone_lengths(joints)
    np.testing.assert_allclose(lengths, np.broadcast_to(S.bone_lengths(S.REST_JOINTS), lengths.shape), atol=1e-12)


def test_root_rotation_turns_about_pelvis_and_trans_moves_it():
    poses = np.zeros((1, 55, 3))
    poses[0, 0] = (0, np.pi / 2, 0)  # turn 90 degrees about y
    trans = np.array([[1.0, 2.0, 3.0]])
    j = S.forward_kinematics(poses, trans)[0]
    np.testing.assert_allclose(j[0], S.REST_JOINTS[0] + trans[0], atol=1e-12)
    rel = Rotation.from_rotvec(poses[0, 0]).apply(S.REST_JOINTS - S.REST_JOINTS[0]) + S.REST_JOINTS[0] + trans[0]
    np.testing.assert_allclose(j, rel, atol=1e-12)


def test_local_rotation_moves_only_descendants():
    poses = np.zeros((1, 55, 3))
    poses[0, 18] = (0, 0, 1.0)  # bend the left elbow
    j = S.forward_kinematics(poses)[0]
    moved = np.flatnonzero(np.linalg.norm(j - S.REST_JOINTS, axis=1) > 1e-9)
    def descends(k):
        while k > 0:
            if k == 18:
                return True
            k = S.PARENTS[k]
        return False
    assert set(moved) == {k for k in range(55) if descends(k) and k != 18}


def test_torch_input_is_differentiable_and_165_layout_accepted():
    poses = torch.zeros(5, 165, dtype=torch.float64, requires_grad=True)
    j = S.forward_kinematics(poses)
    assert j.shape == (5, 55, 3)
    j[:, 20].sum().backward()
    assert poses.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="55, 3"):
        S.forward_kinematics(np.zeros((5, 54, 3)))


def test_rest_joints_from_a_model_file(tmp_path):
    """The optional SMPL-X path, on a fabricated model with the same array names (no licensed file here)."""
    V, nb = 40, 10
    rng = np.random.default_rng(1)
    jreg = rng.random((55, V)); jreg /= jreg.sum(1, keepdims=True)
    model = tmp_path / "model.npz"
    np.savez(model, v_template=rng.normal(size=(V, 3)), shapedirs=rng.normal(size=(V, 3, nb)), J_regressor=jreg)
    betas = rng.normal(size=nb)
    with np.load(model) as m:
        want = m["J_regressor"] @ (m["v_template"] + m["shapedirs"] @ betas)
    np.testing.assert_allclose(S.rest_joints_from_smplx(model, betas), want)
    with pytest.raises(Exception, match="no such file"):
        S.rest_joints_from_smplx(tmp_path / "missing.npz")
