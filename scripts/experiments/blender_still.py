"""The still at the end of notebook 06: generated motion, exported as BVH, opened and rendered by Blender.

The same generation as notebook 06, section 5 (the shipped M3G, the first held-out clip of speaker 2 with
its TextGrid, seed 0, 2 torch threads), written with ``m3g_lite.bvh.write_bvh``, imported by Blender's own
BVH importer headless and rendered with Cycles on the CPU (``scripts/tools/blender_bvh.py still``) at the frame
where the right wrist is highest; then reduced to a 64-colour PNG so the notebook stays small.

    .venv/bin/python scripts/experiments/blender_still.py [--out notebooks/figures/06_blender_still.png]   # needs blender
"""
import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import m3g_lite  # noqa: E402  (sets the headless environment first)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "notebooks" / "figures" / "06_blender_still.png"))
    args = ap.parse_args()
    m3g_lite.setup(seed=0, threads=2)
    from PIL import Image

    from m3g_lite.bvh import write_bvh
    from m3g_lite.data import Beat2Folder
    from m3g_lite.generate import generate_motion
    from m3g_lite.inputs import speech_inputs
    from m3g_lite.skeleton import JOINT_NAMES
    from m3g_lite.stage2 import load_or_train_m3g, predictor_data

    data = predictor_data(ROOT / "data_samples")
    m3g = load_or_train_m3g(ROOT / "checkpoints" / "predictor_m3g.pt", ROOT / "checkpoints" / "tokenizer_mgvqvae.pt", data)
    clip = next(c for c in data.test if c.speaker == 2)
    paths = Beat2Folder(ROOT / "data_samples").paths(clip.id)
    inputs = speech_inputs(paths.wav, textgrid=paths.textgrid)
    gen = generate_motion(m3g, inputs.audio, inputs.words, speaker=clip.speaker, seed=0)
    frame = int(gen.motion.joints()[:, JOINT_NAMES.index("right_wrist"), 1].argmax())
    with tempfile.TemporaryDirectory() as tmp:
        bvh, png = write_bvh(gen.motion, Path(tmp) / "generated.bvh"), Path(tmp) / "still.png"
        subprocess.run(["blender", "-b", "--factory-startup", "--python", str(ROOT / "scripts" / "tools" / "blender_bvh.py"),
                        "--", "still", str(bvh), str(png), str(frame)], check=True, capture_output=True)
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        Image.open(png).convert("RGB").quantize(64).save(out, optimize=True)
    print(f"{clip.id}, frame {frame} of {len(gen.motion)}: wrote {out} ({out.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
