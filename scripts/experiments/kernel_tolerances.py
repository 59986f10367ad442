"""Measure how far two implementations of the same numbers drift apart under each CPU kernel setting.

The tolerances of tests/test_audio.py and tests/test_stream.py come from this script's figures. For each
setting of scripts/tools/cpu_kernels.py a child process computes both sides of every comparison the tests make
(our NumPy spectra against librosa's calls; streamed features against offline ones); the parent prints the
largest difference within each setting (what a test must tolerate) and between settings (how much the
same code moves from one CPU to another, which is what a stored notebook output must not print).

    .venv/bin/python scripts/experiments/kernel_tolerances.py            # every setting this machine offers
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts" / "tools"))
from cpu_kernels import SETTINGS  # noqa: E402


def compute(out: Path) -> None:
    """Child: both sides of each comparison, saved to ``out``."""
    import librosa

    from m3g_lite import audio
    from m3g_lite.audio import SAMPLE_RATE, frame_features, load_audio, loudest_db
    from m3g_lite.data import Beat2Folder
    from m3g_lite.paths import DATA_SAMPLES
    from m3g_lite.stream import StreamFeatures

    arrays = {}
    f = Beat2Folder(DATA_SAMPLES)
    for clip in f.ids():
        y = load_audio(f.paths(clip).wav).samples
        mel = librosa.feature.melspectrogram(y=y, sr=16000, n_fft=1024, hop_length=160, n_mels=64)
        arrays[f"mel/{clip}/ours"], arrays[f"mel/{clip}/ref"] = audio._mel_power(y), mel
        arrays[f"onset/{clip}/ours"] = audio._onset_strength(audio._mel_power(y))
        arrays[f"onset/{clip}/ref"] = librosa.onset.onset_strength(S=librosa.power_to_db(mel), sr=16000,
                                                                   hop_length=160, n_fft=1024)
        arrays[f"rms/{clip}/ours"] = audio._rms(y)
        arrays[f"rms/{clip}/ref"] = librosa.feature.rms(y=y, frame_length=512, hop_length=160)[0]
    speech = load_audio(DATA_SAMPLES / "wave16k" / "1_kal_0_1_1.wav").samples[: 8 * SAMPLE_RATE]
    offline = frame_features(speech, sr=SAMPLE_RATE, bands=True)
    for chunk in (1600, 587, 16000):
        for known in (True, False):
            sf = StreamFeatures(loudest_db(speech) if known else None)
            parts = [sf.push(speech[a:a + chunk]) for a in range(0, len(speech), chunk)]
            streamed = np.concatenate(parts + [sf.finish()])
            cols = slice(None) if known else slice(1, None)  # unknown floor: the onset column differs by design
            arrays[f"stream{'' if known else '-live'}/{chunk}/ours"] = streamed[:, cols]
            arrays[f"stream{'' if known else '-live'}/{chunk}/ref"] = offline[:, cols]
    np.savez(out, **arrays)


def rel(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(max |a - b|, max |a - b| / max |b|): the second is scale-free, as an rtol against the array's range."""
    d = float(np.max(np.abs(a.astype(np.float64) - b.astype(np.float64)))) if a.size else 0.0
    scale = float(np.max(np.abs(b))) or 1.0
    return d, d / scale


def main() -> int:
    if len(sys.argv) == 3 and sys.argv[1] == "--child":
        compute(Path(sys.argv[2]))
        return 0
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, setting in SETTINGS.items():
            out = Path(tmp) / f"{name}.npz"
            env = {**os.environ, **setting["env"]}
            subprocess.run([sys.executable, str(ROOT / "scripts" / "tools" / "cpu_kernels.py"), "--expect", name],
                           env=env, check=True, stdout=subprocess.DEVNULL)
            subprocess.run([sys.executable, __file__, "--child", str(out)], env=env, check=True)
            with np.load(out) as z:
                results[name] = {k: z[k] for k in z.files}
    kinds = sorted({k.split("/")[0] for k in results["native"]})
    print("largest difference, ours against the reference, within one kernel setting (abs, rel to max |ref|):")
    for kind in kinds:
        row = []
        for name, arrays in results.items():
            pairs = [rel(arrays[k], arrays[k[:-4] + "ref"]) for k in arrays if k.startswith(kind + "/") and k.endswith("/ours")]
            row.append(f"{name} {max(p[0] for p in pairs):.2e} / {max(p[1] for p in pairs):.2e}")
        print(f"  {kind:12s} " + "   ".join(row))
    print("largest difference of the same code between kernel settings (ours: native against each):")
    for kind in kinds:
        row = []
        for name in results:
            if name == "native":
                continue
            pairs = [rel(results[name][k], results["native"][k]) for k in results["native"]
                     if k.startswith(kind + "/") and k.endswith("/ours")]
            row.append(f"{name} {max(p[0] for p in pairs):.2e} / {max(p[1] for p in pairs):.2e}")
        print(f"  {kind:12s} " + "   ".join(row))
    print(json.dumps({"settings": list(results)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
