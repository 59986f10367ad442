"""The course site: built from the notebooks, opened in headless Chromium, images rendered."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from m3g_lite.course.colab import colab_url
from m3g_lite.course.site import build_site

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
    assert sorted(p.stem for p in pages[1:] if p.stem != "guide") == stems
    assert "guide" in {p.stem for p in pages} and 'href="guide.html"' in (out / "index.html").read_text()
    index = (out / "index.html").read_text()
    assert all(f'href="{s}.html"' in index for s in stems) and "Learning goals" not in index  # goals as lists
    assert index.count("<li>") >= 2 * len(stems)
    assert all(f'class="colab" href="{colab_url(s)}"' in index for s in stems)  # an "Open in Colab" badge per lesson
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


# After MathJax's queue has run: how many typeset formulas, and how much LaTeX source is left in the text of
# the markdown cells (code and outputs may hold a "$" of their own).
MATH_PROBE = """<script>window.addEventListener('load', () => {
  const report = () => {
    const prose = [...document.querySelectorAll('.jp-MarkdownOutput')].map(e => e.innerText).join(' ');
    document.body.setAttribute('data-math', document.querySelectorAll('.MathJax, .MathJax_Display').length);
    document.body.setAttribute('data-latex-left', (prose.match(/\\$\\$|\\\\\\|/g) || []).length);
  };
  if (window.MathJax && window.MathJax.Hub) { MathJax.Hub.Queue(report); }
  else { document.body.setAttribute('data-math', 'no MathJax'); }
});</script></body>"""


@needs_chromium
def test_formulas_are_typeset_offline_on_every_page(site, tmp_path):
    """No page shows LaTeX source where a formula should be: MathJax (the site's own copy) typesets them."""
    out, pages = site
    assert (out / "mathjax" / "MathJax.js").is_file()
    typeset = {}
    for page in pages[1:]:
        text = page.read_text()
        formulas = len(re.findall(r"\$\$", text)) // 2 - 1  # the template's own config names "$$" twice (one pair)
        probe = page.with_name(f"probe_{page.name}")
        probe.write_text(text.replace("</body>", MATH_PROBE, 1))
        dom = chromium(tmp_path, "--virtual-time-budget=20000", "--dump-dom", probe.as_uri())
        probe.unlink()
        got = re.search(r'data-math="([^"]*)" data-latex-left="(\d+)"', dom)
        assert got, f"{page.name}: the probe did not report (MathJax did not load?)"
        assert int(got.group(2)) == 0, f"{page.name}: {got.group(2)} pieces of LaTeX source left in the prose"
        typeset[page.stem] = int(got.group(1))
        assert typeset[page.stem] >= formulas, (page.name, typeset[page.stem], formulas)
    assert typeset["02_vector_quantization"] >= 1  # lesson 02's nearest-code expansion, at least


def test_student_site_needs_the_student_edition(tmp_path):
    with pytest.raises(FileNotFoundError, match="student-edition"):
        build_site(tmp_path / "s", "student", notebooks_dir=tmp_path / "empty")
    with pytest.raises(ValueError, match="edition"):
        build_site(tmp_path / "s", "teacher")
