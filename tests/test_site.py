"""The course site: built from the notebooks, opened in headless Chromium, images rendered."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from m3g_lite.site import build_site

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")
# Offline and headless (no display, no GPU, no sandbox for root in a container).
FLAGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
         "--disable-extensions", "--disable-background-networking", "--disable-sync", "--mute-audio"]


def chromium(tmp: Path, *args: str) -> str:
    run = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={tmp / 'profile'}", *args],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    return run.stdout


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    pages = build_site(out, "instructor")
    return out, pages


def test_every_notebook_has_a_page_and_the_front_page_links_them(site):
    out, pages = site
    stems = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert sorted(p.stem for p in pages[1:]) == stems
    index = (out / "index.html").read_text()
    assert all(f'href="{s}.html"' in index for s in stems) and "Learning goals" not in index  # goals as lists
    assert index.count("<li>") >= 2 * len(stems)
    lesson = (out / "03_vqvae_tokenizer.html").read_text()
    assert 'href="02_vector_quantization.html"' in lesson and 'href="04_multi_granular_tokens.html"' in lesson
    assert not re.search(r'(src|href)="https?://', lesson)  # nothing loads from the network


@needs_chromium
def test_front_page_and_a_lesson_render_with_their_images(site, tmp_path):
    out, _ = site
    shot = tmp_path / "index.png"
    chromium(tmp_path, "--window-size=1100,1400", f"--screenshot={shot}", (out / "index.html").as_uri())
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("L"))
    assert img.shape == (1400, 1100) and img.std() > 10  # text on the page, not a blank screen
    # a lesson: every embedded image must have decoded (naturalWidth > 0) once the page has loaded
    lesson = (out / "01_motion_as_data.html").read_text()
    n_img = len(re.findall(r"<img\b", lesson))
    probe = tmp_path / "probe.html"
    probe.write_text(lesson.replace("</body>", "<script>window.addEventListener('load', () => {"
                                    "const ok = [...document.images].filter(i => i.complete && i.naturalWidth > 0);"
                                    "document.body.setAttribute('data-images-ok', ok.length);});</script></body>", 1))
    dom = chromium(tmp_path, "--virtual-time-budget=10000", "--dump-dom", probe.as_uri())
    ok = int(re.search(r'data-images-ok="(\d+)"', dom).group(1))
    assert n_img >= 4 and ok == n_img
    tall = tmp_path / "lesson.png"
    chromium(tmp_path, "--window-size=1100,5000", f"--screenshot={tall}", (out / "01_motion_as_data.html").as_uri())
    colour = np.asarray(Image.open(tall).convert("HSV"))[..., 1]
    assert (colour > 80).mean() > 0.01  # the figures' colours are on the page, not only grey text
    if (ROOT / ".cache").is_dir():  # kept for a person to look at (gitignored)
        shutil.copy(shot, ROOT / ".cache" / "site_index.png")
        shutil.copy(tall, ROOT / ".cache" / "site_lesson.png")


def test_student_site_needs_the_student_edition(tmp_path):
    with pytest.raises(FileNotFoundError, match="student-edition"):
        build_site(tmp_path / "s", "student", notebooks_dir=tmp_path / "empty")
    with pytest.raises(ValueError, match="edition"):
        build_site(tmp_path / "s", "teacher")
