"""BVH export (m3g_lite.bvh): read back by an independent parser (PyPI's ``bvh``) and by Blender's own importer
(Debian's ``blender``, headless), the joints land where m3g_lite's forward kinematics puts them."""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from m3g_lite.bvh import euler_from_axis_angle, write_bvh
from m3g_lite.motion import Motion
from m3g_lite.skeleton import JOINT_NAMES, PARENTS, REST_JOINTS, forward_kinematics

ROOT = Path(__file__).resolve().parent.parent
NPZ = ROOT / "data_samples" / "smplxflame_30" / "1_kal_0_1_1.npz"
WAV = ROOT / "data_samples" / "wave16k" / "1_kal_0_1_1.wav"
BLENDER_SCRIPT = ROOT / "scripts" / "tools" / "blender_bvh.py"
needs_blender = pytest.mark.skipif(shutil.which("blender") is None, reason="blender not installed (.ci/run installs it)")


def positions_from_parser(path: Path, frames: list[int]) -> np.ndarray:
    """(F, J, 3) joint positions computed from what PyPI's bvh parser reads: offsets, channel orders, values."""
    import bvh
    from scipy.spatial.transform import Rotation

    doc = bvh.Bvh(path.read_text())
    out = np.zeros((len(frames), len(JOINT_NAMES), 3))
    for n, f in enumerate(frames):
        world, pos = {}, {}
        for j, name in enumerate(JOINT_NAMES):  # parents come before children in this order
            channels = doc.joint_channels(name)
            values = doc.frame_joint_channels(f, name, channels)
            order = "".join(c[0] for c in channels if c.endswith("rotation"))
            R = Rotation.from_euler(order, [v for c, v in zip(channels, values) if c.endswith("rotation")],
                                    degrees=True).as_matrix()
            offset = np.array(doc.joint_offset(name), float)
            if j == 0:
                pos[j] = offset + [v for c, v in zip(channels, values) if c.endswith("position")]
                world[j] = R
            else:
                q = PARENTS[j]
                pos[j], world[j] = pos[q] + world[q] @ offset, world[q] @ R
        out[n] = [pos[j] for j in range(len(JOINT_NAMES))]
    return out


def test_an_independent_parser_reads_back_forward_kinematics(tmp_path):
    import bvh

    m = Motion.load(NPZ)
    path = write_bvh(m, tmp_path / "clip.bvh")
    doc = bvh.Bvh(path.read_text())
    assert sorted(doc.get_joints_names()) == sorted(JOINT_NAMES) and doc.nframes == len(m)
    assert abs(doc.frame_time - 1 / 30) < 1e-6
    frames = [0, len(m) // 2, len(m) - 1]
    err = np.abs(positions_from_parser(path, frames) - forward_kinematics(m.poses, m.trans)[frames]).max()
    assert err < 1e-5  # metres: 6 decimals of a degree and of a metre


def test_the_users_rest_joints_are_the_offsets(tmp_path):
    rest = REST_JOINTS * 1.1  # a taller person
    m = Motion.load(NPZ).slice(0, 5)
    path = write_bvh(m, tmp_path / "tall.bvh", rest_joints=rest)
    err = np.abs(positions_from_parser(path, [0, 4]) - forward_kinematics(m.poses, m.trans, rest)[[0, 4]]).max()
    assert err < 1e-5


def test_euler_angles_are_exact_at_gimbal_lock():
    from scipy.spatial.transform import Rotation

    x90 = np.array([[np.pi / 2, 0, 0], [0.3, 0.2, -0.1], [0.0, 0.0, 0.0]])  # the first has x = 90 degrees
    z, x, y = np.radians(euler_from_axis_angle(x90)).T
    got = Rotation.from_euler("ZXY", np.stack([z, x, y], 1)).as_matrix()
    assert np.abs(got - Rotation.from_rotvec(x90).as_matrix()).max() < 1e-12


def test_export_verb_and_its_errors(tmp_path, capsys):
    from m3g_lite.cli import main

    out = tmp_path / "clip.bvh"
    assert main(["export", str(NPZ), "-o", str(out)]) == 0
    assert out.read_text().startswith("HIERARCHY\nROOT pelvis") and "Zrotation Xrotation Yrotation" in capsys.readouterr().out
    np.save(tmp_path / "bad.npy", np.zeros((3, 3)))
    before = out.read_bytes()
    assert main(["export", str(NPZ), "-o", str(out), "--rest-joints", str(tmp_path / "bad.npy")]) == 2
    err = capsys.readouterr().err
    assert "bad.npy: field 'array': expected (55, 3) finite joint positions" in err and err.count("\n") == 1
    assert out.read_bytes() == before  # nothing on disk lost


def blender_positions(path: Path, out: Path, frames: list[int]) -> dict:
    cmd = ["blender", "-b", "--factory-startup", "--python", str(BLENDER_SCRIPT), "--", "positions", str(path),
           str(out), *map(str, frames)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and out.exists(), run.stdout[-3000:] + run.stderr[-3000:]
    return json.loads(out.read_text())


@needs_blender
def test_blender_imports_generated_motion_within_a_millimetre(tmp_path):
    """The must-show: a BVH of *generated* motion (the shipped M3G on a corpus wav) opened by Blender's own
    importer, every bone's head within 1 mm of m3g_lite's forward kinematics at sampled frames."""
    from m3g_lite.cli import main

    npz, bvh_path = tmp_path / "gen.npz", tmp_path / "gen.bvh"
    assert main(["generate", str(WAV), "-o", str(npz), "--bvh", str(bvh_path), "--threads", "1", "--json"]) == 0
    m = Motion.load(npz)
    frames = [0, 1, len(m) // 3, len(m) // 2, len(m) - 1]
    got = blender_positions(bvh_path, tmp_path / "heads.json", frames)
    assert got["n_frames"] == len(m) and got["fps"] == 30 and sorted(got["joints"]) == sorted(JOINT_NAMES)
    blender = np.stack([np.array(got["joints"][name]) for name in JOINT_NAMES], axis=1)  # (F, J, 3)
    err = np.linalg.norm(blender - forward_kinematics(m.poses, m.trans)[frames], axis=-1)  # (F, J) metres
    assert err.max() < 1e-3, f"worst joint {JOINT_NAMES[err.max(0).argmax()]}: {err.max() * 1e3:.3f} mm"
