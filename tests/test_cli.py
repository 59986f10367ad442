"""The command line: every verb has --help, render writes files, bad input is one clear line."""
import subprocess
from pathlib import Path
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from m3g_lite.cli import build_parser, main
from m3g_lite.motion import Motion


def verbs():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "verb")
    return sorted(sub.choices)


def test_expected_verbs_exist():
    assert {"info", "render", "doctor"} <= set(verbs())


def test_every_verb_is_in_the_lazy_table_and_its_own_parser_knows_it():
    from m3g_lite.cli import GROUPS

    assert set(GROUPS) == set(verbs())
    for verb in GROUPS:
        sub = next(a for a in build_parser(verb)._actions if a.dest == "verb")
        assert verb in sub.choices and set(sub.choices) <= set(GROUPS)


def test_a_verb_imports_only_its_own_group():
    code = ("import sys; from m3g_lite.cli import build_parser; build_parser('generate'); "
            "print(' '.join(sorted(m for m in sys.modules if m.startswith('m3g_lite.'))))")
    loaded = set(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split())
    assert "m3g_lite.cli.generate" in loaded
    assert not loaded & {"m3g_lite.cli.data", "m3g_lite.cli.course", "m3g_lite.cli.measure", "m3g_lite.cli.train",
                         "m3g_lite.corpus", "m3g_lite.course.guide", "m3g_lite.evaluate"}


@pytest.mark.parametrize("verb", verbs())
def test_every_verb_has_help(verb, capsys):
    with pytest.raises(SystemExit) as e:
        main([verb, "--help"])
    assert e.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_render_gif_from_the_command_line(tmp_path):
    m = Motion.rest(12)
    m.poses[:, 19, 2] = np.linspace(0, 1.2, 12)  # bend the right elbow
    npz = m.save(tmp_path / "1_test_0_1_1.npz")
    out = tmp_path / "clip.gif"
    assert main(["render", str(npz), "-o", str(out), "--every", "3"]) == 0
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 4 and frames.shape[-1] in (3, 4)


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.npz"
    np.savez(bad, poses=np.zeros((5, 3)))
    proc = subprocess.run([sys.executable, "-m", "m3g_lite", "render", str(bad), "-o", str(tmp_path / "x.gif")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: ") and "bad.npz" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.gif").exists()


def test_train_feature_net_trains_ships_and_reports_its_held_out_error(tmp_path, capsys):
    """The verb runs m3g_lite.feature_net.train_feature_net and held_out_l1 (the library's, not its own)."""
    import json

    import torch

    from m3g_lite.feature_net import MotionAutoencoder, held_out_l1
    from m3g_lite.stage1 import tokenizer_data
    from m3g_lite.checkpoint import load_checkpoint

    data = Path(__file__).resolve().parents[1] / "data_samples"
    out = tmp_path / "fnet.pt"
    assert main(["train-feature-net", "--data", str(data), "--steps", "2", "--batch-size", "4", "-o", str(out),
                 "--json"]) == 0
    said = json.loads(capsys.readouterr().out)
    assert said["steps"] == 2 and said["checkpoint"] == str(out) and said["held_out_features"][1] == 64
    net = MotionAutoencoder()
    load_checkpoint(out, net)
    motions = tokenizer_data(data).eval_motions
    assert abs(held_out_l1(net.eval(), motions) - said["held_out_l1"]) < 1e-4  # the shipped weights give it again
    x = torch.from_numpy(motions[0].to_features()[:len(motions[0]) // 32 * 32, :330])[None]  # written out: L1 of Rot6D
    with torch.no_grad():
        assert abs(held_out_l1(net, motions[:1]) - float(torch.nn.functional.l1_loss(net(x), x))) < 1e-6
