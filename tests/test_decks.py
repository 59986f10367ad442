"""The figures worth a slide (m3g_lite.course.decks): the guide's thumbnails, and the slide decks opened in Chromium."""
from __future__ import annotations

import html
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from m3g_lite.course import decks, guide, sessions
from m3g_lite.course.lessons import lesson_info

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ROOT / "notebooks"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def course():
    """(sessions, lessons, figures) of the shipped notebooks, as the site builds its decks from them."""
    paths = sorted(NOTEBOOKS.glob("*.ipynb"))
    lessons = {p.stem: lesson_info(json.loads(p.read_text()), p.stem) for p in paths}
    return sessions.session_plans(NOTEBOOKS), lessons, guide.guide_figures(NOTEBOOKS)


def test_every_figure_of_a_session_is_on_exactly_one_slide(course):
    sessions, lessons, figures = course
    taught = [f for f in figures if f.stem[:2] <= "07"]  # the sessions hold notebooks 00-07
    assert len(taught) >= 25
    shown = []
    for ses in sessions:
        page = decks.deck_html(ses, len(sessions), lessons, figures)
        shown += [f for f in taught if f"{html.escape(f.section)}, figure {f.number}\"" in page
                  and any(q.stem == f.stem for q in ses.parts)]
        assert "http://" not in page and "https://" not in page  # nothing from the network
        assert page.count('<section class="slide">') >= 2  # a title and a closing slide at least
    assert sorted(shown) == sorted(taught)


def test_each_notebook_s_equations_come_once_where_it_starts(course):
    sessions, lessons, figures = course
    seen = {}
    for ses in sessions:
        page = decks.deck_html(ses, len(sessions), lessons, figures)
        for stem, eqs in decks.EQUATIONS.items():
            for label, _ in eqs:
                if html.escape(label) in page:
                    seen.setdefault(label, []).append(ses.number)
    assert set(seen) == {label for eqs in decks.EQUATIONS.values() for label, _ in eqs}
    assert all(len(v) == 1 for v in seen.values()), seen


def test_a_figure_slide_reads_the_image_and_takeaway_the_notebook_stores():
    nb = json.loads((NOTEBOOKS / "02_vector_quantization.ipynb").read_text())
    figs = decks.figure_slides(nb, "02_vector_quantization")
    assert [f.number for f in figs] == list(range(1, len(figs) + 1)) and len(figs) >= 4
    for f in figs:
        assert f.data[:8] == b"\x89PNG\r\n\x1a\n" and f.mime == "image/png"
        assert f.takeaway and not f.takeaway.startswith("*Takeaway")
    assert figs == guide.lesson_plan(nb, "02_vector_quantization")["slides"]


def test_thumbnails_are_small_and_the_folder_holds_only_them(tmp_path):
    from PIL import Image

    nb = json.loads((NOTEBOOKS / "02_vector_quantization.ipynb").read_text())
    figs = decks.figure_slides(nb, "02_vector_quantization")
    (tmp_path / "stale.png").write_bytes(b"old")
    written = decks.write_thumbnails(tmp_path, figs)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in written)
    for f, p in zip(figs, written):
        im, full = Image.open(p), Image.open(__import__("io").BytesIO(f.data))
        assert im.width == min(full.width, decks.THUMB_WIDTH) and abs(im.height / im.width - full.height / full.width) < 0.01
        assert p.stat().st_size < 60_000


def test_the_committed_guide_shows_every_figure_it_recommends():
    text = guide.GUIDE.read_text()
    for f in guide.guide_figures(NOTEBOOKS):
        ref = f"({guide.FIGURES}/{decks.figure_file(f)})"
        assert ref in text, ref
        assert (guide.GUIDE.parent / guide.FIGURES / decks.figure_file(f)).is_file()
    on_disk = {p.name for p in (guide.GUIDE.parent / guide.FIGURES).glob("*.png")}
    assert on_disk == {decks.figure_file(f) for f in guide.guide_figures(NOTEBOOKS)}  # no stale picture


def test_check_guide_names_a_missing_picture(tmp_path):
    path = guide.write_guide(tmp_path / "g.md", NOTEBOOKS)
    gone = sorted((tmp_path / guide.FIGURES).glob("*.png"))[0]
    gone.unlink()
    assert guide.check_guide(path, NOTEBOOKS) == [f"{gone}: missing (run python -m m3g_lite student-edition)"]


def test_md_inline():
    assert decks.md_inline("**a** *b* `c<d>` $x_i$") == "<b>a</b> <i>b</i> <code>c&lt;d&gt;</code> $x_i$"
    assert decks.md_inline("2 * 3 * 4") == "2 * 3 * 4"  # a product is not italics


@pytest.mark.slow  # a browser, six decks: about 30 s
@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_every_slide_of_every_deck_renders_in_chromium(tmp_path):
    """Each deck as the instructor site holds it (decks/ beside the site's MathJax), opened from disk in
    Chromium: every slide shows when its number is asked for, draws something, and its images decode; every
    equation is typeset by MathJax without an error; the page asks the network for nothing."""
    from io import BytesIO

    from PIL import Image
    from playwright.sync_api import sync_playwright

    from m3g_lite.course import site

    site.copy_mathjax(tmp_path)
    written = site._decks(tmp_path, NOTEBOOKS, [lesson_info(json.loads(p.read_text()), p.stem)
                                                for p in sorted(NOTEBOOKS.glob("*.ipynb"))])
    assert len(written) == len(sessions.session_plans(NOTEBOOKS))
    remote = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                    args=["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"])
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        page.on("request", lambda r: remote.append(r.url) if not r.url.startswith(("file:", "data:", "about:")) else None)
        for deck in written:
            n = deck.read_text().count('<section class="slide">')
            equations = deck.read_text().count('<div class="tex">')
            page.goto(deck.as_uri())
            page.wait_for_function("() => window.MathJax && MathJax.isReady && MathJax.Hub.queue.pending === 0",
                                   timeout=60_000)
            typeset = page.evaluate("document.querySelectorAll('.eq .MathJax_Display').length")
            errors = page.evaluate("document.querySelectorAll('.MathJax_Error, merror, .merror').length")
            assert (typeset, errors) == (equations, 0), deck.name
            for k in range(1, n + 1):
                page.goto(f"{deck.as_uri()}#{k}")
                page.wait_for_timeout(100)
                on = page.evaluate("[...document.querySelectorAll('.slide')].findIndex(s => s.classList.contains('on'))")
                assert on == k - 1, (deck.name, k)
                shot = np.asarray(Image.open(BytesIO(page.screenshot())).convert("L"), dtype=float)
                assert shot.std() > 5, f"{deck.name} slide {k} is blank"
                bad = page.evaluate("[...document.querySelectorAll('.slide.on img')]"
                                    ".filter(i => !(i.complete && i.naturalWidth > 0)).length")
                assert bad == 0, f"{deck.name} slide {k}: an image does not decode"
            page.keyboard.press("Home")
            page.keyboard.press("ArrowRight")
            assert re.search(r"#2$", page.url), page.url  # the keys move through the deck
        browser.close()
    assert remote == []
