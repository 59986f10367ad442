"""The README's command examples are real: every ``python -m m3g_lite ...`` line of its code blocks parses
with the course's parser (verbs, flags and choices as documented, optional parts in [brackets] both left
out and put in), and the cheap ones run on the corpus. The documentation cannot drift from the verbs."""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from m3g_lite.cli import build_parser, main

ROOT = Path(__file__).resolve().parent.parent
CLIP = "1_kal_0_1_1"
# placeholders of the README -> real paths of the checkout (outputs go under tmp, see _argv)
PLACES = {"DIR": "data_samples", "$M3G_BEAT2": "data_samples", "ID": CLIP,
          "CLIP.npz": f"data_samples/smplxflame_30/{CLIP}.npz", "CLIP.wav": f"data_samples/wave16k/{CLIP}.wav",
          "speech.wav": f"data_samples/wave16k/{CLIP}.wav", "X.TextGrid": f"data_samples/textgrid/{CLIP}.TextGrid"}


def readme_commands() -> list[str]:
    """Every ``python -m m3g_lite`` command in the README's fenced blocks, continuation lines joined,
    comments dropped."""
    text = (ROOT / "README.md").read_text()
    out = []
    for block in re.findall(r"^```[^\n]*\n(.*?)^```", text, re.S | re.M):
        joined = re.sub(r"\\\n\s*", " ", block)
        for line in joined.splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("python -m m3g_lite "):
                out.append(line)
    return out


def forms(command: str) -> list[str]:
    """The command with every [optional part] left out, and with each put in (first alternative of a|b)."""
    opt = re.compile(r"\[([^\[\]]*)\]")
    least = opt.sub("", command)
    most = opt.sub(lambda m: m.group(1).split("|")[0], command)
    return [least, most]


INPUTS = ("--tokenizer", "--checkpoint", "--baseline", "--rest-joints")  # flags whose file must exist: made empty under tmp


def _argv(command: str, tmp_path: Path) -> list[str]:
    words = shlex.split(command.replace("...", ""))[3:]  # after "python -m m3g_lite"
    out = []
    for w in words:
        w = PLACES.get(w, w.replace("data_samples/smplxflame_30/ID.npz", PLACES["CLIP.npz"]))
        if not w.startswith(("data_samples", "-")) and (Path(w).suffix in (".pt", ".npz", ".mp4", ".gif", ".jsonl", ".bvh", ".npy")
                                                         or w in ("site/", "OUT_DIR")):
            path = tmp_path / w  # an output, or a checkpoint the verb reads: never the checkout's
            path.parent.mkdir(parents=True, exist_ok=True)
            if out and out[-1] in INPUTS or (words[0] == "slide" and w.endswith(".npz")):  # files the verb reads
                path.touch()
            w = str(path)
        if out and out[-1] == "--save-dir" and not w.startswith(str(tmp_path)):  # a sweep's folder: made empty
            (tmp_path / "sweep").mkdir(exist_ok=True)
            w = str(tmp_path / "sweep")
        if out and out[-1] == "--device" and w.startswith("cuda"):
            import torch

            w = w if torch.cuda.is_available() else "cpu"  # the README's GPU recipe, parsed on a CPU machine
        out.append(w)
    return out


COMMANDS = readme_commands()


def test_the_readme_documents_every_verb():
    verbs = {c.split()[3] for c in COMMANDS}
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "verb")
    assert len(COMMANDS) >= 15 and verbs == set(sub.choices), set(sub.choices) ^ verbs


@pytest.mark.parametrize("command", COMMANDS)
def test_readme_command_parses(command, tmp_path):
    parser = build_parser()
    for form in forms(command):
        args = parser.parse_args(_argv(form, tmp_path))  # argparse exits (SystemExit) on a drifted flag
        assert callable(args.func), form


def test_the_check_catches_a_drifted_flag(tmp_path):
    with pytest.raises(SystemExit):
        build_parser().parse_args(_argv("python -m m3g_lite info data_samples --jsonn", tmp_path))


@pytest.mark.parametrize("command", [c for c in COMMANDS if c.split()[3] in ("info", "generate")])
def test_cheap_readme_commands_run_on_the_corpus(command, tmp_path, capsys):
    form = forms(command)[0]
    if " --transcript" in form or "torchrun" in form:
        pytest.skip("alignment is tested in tests/test_generate.py")
    assert main(_argv(form, tmp_path)) == 0, form
    assert capsys.readouterr().out.strip()
