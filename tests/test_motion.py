"""Motion: BEAT2 npz io, foot contacts, the feature vector and the body parts."""

import numpy as np
import pytest

from m3g_lite import DataError
from m3g_lite.motion import FEATURE_DIM, PART_DIMS, Motion, features_from_parts, part_features
from m3g_lite.rotations import axis_angle_to_matrix
from m3g_lite.skeleton import PARTS


def random_motion(T=40, seed=0):
    rng = np.random.default_rng(seed)
    return Motion(rng.normal(0, 0.3, (T, 55, 3)), rng.normal(0, 0.2, (T, 100)), rng.normal(0, 0.1, (T, 3)),
                  betas=rng.normal(size=300))


def test_npz_round_trip_keeps_beat2_keys_dtypes_shapes(tmp_path):
    m = random_motion()
    path = m.save(tmp_path / "2_test_0_1_1.npz")
    with np.load(path, allow_pickle=False) as z:  # BEAT2 files load without pickle
        got = {k: (z[k].dtype, z[k].shape) for k in z.files}
    assert got == {
        "poses": (np.float32, (40, 165)), "trans": (np.float64, (40, 3)), "betas": (np.float32, (300,)),
        "expressions": (np.float64, (40, 100)), "mocap_frame_rate": (np.int64, ()),
        "model": (np.dtype("<U9"), ()), "gender": (np.dtype("<U7"), ()),
    }
    back = Motion.load(path)
    np.testing.assert_array_equal(back.poses, m.poses)
    np.testing.assert_array_equal(back.trans, m.trans)
    np.testing.assert_array_equal(back.expressions, m.expressions)
    np.testing.assert_array_equal(back.betas, m.betas)


def test_save_is_byte_deterministic_and_atomic(tmp_path, monkeypatch):
    m = random_motion()
    a, b = m.save(tmp_path / "a.npz"), m.save(tmp_path / "b.npz")
    assert a.read_bytes() == b.read_bytes()
    before = a.read_bytes()
    import m3g_lite.motion as mm

    def broken(f, arrays, compressed):
        f.write(b"half a file")
        raise RuntimeError("disk full")

    monkeypatch.setattr(mm, "_write_npz", broken)
    with pytest.raises(RuntimeError):
        random_motion(seed=1).save(a)
    assert a.read_bytes() == before  # the old file survives
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz", "b.npz"]  # no temp file left


def test_foot_contacts_standing_vs_walking():
    T = 60
    stand = Motion.rest(T)
    assert stand.foot_contacts().shape == (T, 4) and stand.foot_contacts().all()
    walk = Motion.rest(T)
    walk.trans[:, 2] = np.arange(T) * 0.03  # 0.9 m/s forward: 3 cm per frame > 1 cm threshold
    assert not walk.foot_contacts().any()
    # A left step: the left leg swings (hip flexion) during frames 20-30 only.
    step = Motion.rest(T)
    phase = np.clip((np.arange(T) - 20) / 10, 0, 1)
    step.poses[:, 1, 0] = -0.4 * np.sin(np.pi * phase)  # left hip
    c = step.foot_contacts()
    assert c[:19, [0, 2]].all() and c[31:, [0, 2]].all()  # planted before and after
    assert not c[21:29, [0, 2]].any()  # lifted while swinging
    assert c[:, [1, 3]].all()  # the right foot never moves
    np.testing.assert_array_equal(c[-1], c[-2])  # last frame repeats the previous one


def test_features_round_trip_and_layout():
    m = random_motion()
    f = m.to_features()
    assert f.shape == (40, FEATURE_DIM) and f.dtype == np.float32
    np.testing.assert_array_equal(f[:, 330:430], m.expressions)
    np.testing.assert_allclose(f[:, 434:437], m.trans, atol=1e-6)
    back = Motion.from_features(f)
    np.testing.assert_allclose(axis_angle_to_matrix(back.poses), axis_angle_to_matrix(m.poses), atol=1e-5)


def test_part_split_widths_and_inverse():
    f = random_motion().to_features()
    parts = part_features(f)
    assert {k: v.shape[1] for k, v in parts.items()} == PART_DIMS == {"upper": 78, "hands": 180, "lower": 61, "face": 106}
    np.testing.assert_array_equal(parts["upper"][:, :6], f[:, 3 * 6:3 * 6 + 6])  # spine1 first
    back = features_from_parts(parts)
    modelled = [j for idx in PARTS.values() for j in idx]
    rot, rot_back = f[:, :330].reshape(40, 55, 6), back[:, :330].reshape(40, 55, 6)
    np.testing.assert_array_equal(rot_back[:, modelled], rot[:, modelled])
    np.testing.assert_array_equal(back[:, 330:], f[:, 330:])
    np.testing.assert_array_equal(rot_back[:, [23, 24]], np.tile([1, 0, 0, 0, 1, 0], (40, 2, 1)))  # eyes at identity


def _write(path, **arrays):
    base = dict(poses=np.zeros((10, 165), np.float32), trans=np.zeros((10, 3)), betas=np.zeros(300, np.float32),
                expressions=np.zeros((10, 100)), mocap_frame_rate=np.array(30))
    base.update(arrays)
    np.savez(path, **{k: v for k, v in base.items() if v is not None})
    return path


@pytest.mark.parametrize("change, field, expected", [
    (dict(poses=np.zeros((10, 162), np.float32)), "poses", "shape"),
    (dict(trans=np.zeros((9, 3))), "trans", "shape"),
    (dict(expressions=np.zeros((10, 50))), "expressions", "shape"),
    (dict(poses=np.full((10, 165), np.nan, np.float32)), "poses", "finite"),
    (dict(trans=np.full((10, 3), np.inf)), "trans", "finite"),
    (dict(expressions=None), "expressions", "BEAT2 keys"),
    (dict(mocap_frame_rate=np.array(60)), "mocap_frame_rate", "30"),
])
def test_bad_npz_names_file_field_and_expectation(tmp_path, change, field, expected):
    path = _write(tmp_path / "bad.npz", **change)
    with pytest.raises(DataError) as e:
        Motion.load(path)
    msg = str(e.value)
    assert "bad.npz" in msg and f"'{field}'" in msg and expected in msg


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        Motion.load(tmp_path / "nope.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(DataError, match="junk.npz.*not numpy's") as e:
        Motion.load(tmp_path / "junk.npz")
    assert "allow_pickle" not in str(e.value) and "unsafe" not in str(e.value)  # never advice to load unsafely
    (tmp_path / "cut.npz").write_bytes(b"PK\x03\x04" + b"\0" * 20)  # a zip header, then nothing
    with pytest.raises(DataError, match="cut.npz.*readable"):
        Motion.load(tmp_path / "cut.npz")


def test_npz_checks_only_what_it_uses(tmp_path):
    """An extra key holding pickled objects is never read; one in a used key is refused by name; 29.97 fps and
    integer poses are refused, not truncated or taken as radians."""
    path = _write(tmp_path / "extra.npz", notes=np.array([{"a": 1}], dtype=object))
    assert len(Motion.load(path)) == 10
    with pytest.raises(DataError, match="'gender'.*pickled"):
        Motion.load(_write(tmp_path / "g.npz", gender=np.array([{"a": 1}], dtype=object)))
    with pytest.raises(DataError, match="'mocap_frame_rate'.*whole number.*29.97"):
        Motion.load(_write(tmp_path / "ntsc.npz", mocap_frame_rate=np.array(29.97)))
    with pytest.raises(DataError, match="'poses'.*floating-point"):
        Motion.load(_write(tmp_path / "int.npz", poses=np.zeros((10, 165), np.int16)))


def test_other_frame_rate_resamples_on_request(tmp_path):
    T = 121  # 2 s at 60 fps
    t = np.arange(T) / 60
    poses = np.zeros((T, 165), np.float32)
    poses[:, 19 * 3 + 2] = 0.5 * np.sin(2 * np.pi * t)  # right elbow, 1 Hz
    trans = np.stack([t, np.zeros(T), np.zeros(T)], 1)
    path = _write(tmp_path / "m60.npz", poses=poses, trans=trans, expressions=np.zeros((T, 100)), mocap_frame_rate=np.array(60))
    m = Motion.load(path, resample=True)
    assert len(m) == 61 and m.fps == 30
    t30 = np.arange(61) / 30
    np.testing.assert_allclose(m.poses[:, 19, 2], 0.5 * np.sin(2 * np.pi * t30), atol=1e-6)
    np.testing.assert_allclose(m.trans[:, 0], t30, atol=1e-9)


def test_long_clips_convert_in_chunks_to_the_same_numbers():
    """Motion.joints and Motion.from_features work 2048 frames at a time (flat memory): the same numbers."""
    from m3g_lite.rotations import rot6d_to_axis_angle
    from m3g_lite.skeleton import forward_kinematics

    r = np.random.default_rng(0)
    T = 5000
    m = Motion(0.4 * r.standard_normal((T, 55, 3)), 0.1 * r.standard_normal((T, 100)), r.standard_normal((T, 3)))
    assert np.array_equal(m.joints(), forward_kinematics(m.poses.astype(np.float64), m.trans))
    f = m.to_features()
    whole = rot6d_to_axis_angle(f[:, :330].reshape(T, 55, 6).astype(np.float64)).astype(np.float32)
    assert np.array_equal(Motion.from_features(f).poses, whole)
