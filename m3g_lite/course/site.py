"""The course as a static web site, built from the executed notebooks.

``python -m m3g_lite site -o DIR [--edition instructor|student]`` writes
``DIR/index.html`` (the front page: every lesson with its learning goals, run
time and figure count) and one page per notebook (nbconvert's HTML export, so
figures, GIF animations and tables are embedded in the page, no other files
needed), each with links to the front page and the lessons before and after.
Everything is local: no page loads anything from the network (the front page's "Open in Colab"
badges are plain links in the page's own style, not Colab's remote image). Formulas are typeset
by MathJax 2.7, the version nbconvert's pages are written for, copied into
``DIR/mathjax/`` from the PyPI package ``jupyter-server-mathjax`` (which ships it
for Jupyter), so a page opened from disk shows lesson 02's formulas typeset.

The student edition (``student/``, :mod:`m3g_lite.course.edition`) gives the same site
with the exercise solutions replaced by stubs and the answers left out; the instructor
edition adds ``guide.html``, the instructor's guide (:mod:`m3g_lite.course.guide`).
"""
from __future__ import annotations

import html
import json
import re
from pathlib import Path

from .colab import colab_url
from .decks import md_inline
from .lessons import lesson_info
from ..paths import NOTEBOOKS, STUDENT

__all__ = ["build_site", "copy_mathjax", "MATHJAX_URL"]

_STYLE = """
body{font-family:system-ui,-apple-system,'DejaVu Sans',sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;
color:#222;line-height:1.45}
h1{font-size:1.8em;margin-bottom:.2em} .lead{color:#555;margin-top:0}
.lesson{border:1px solid #ddd;border-radius:8px;padding:.8em 1.1em;margin:1em 0}
.lesson h2{margin:.1em 0 .3em;font-size:1.2em} .meta{color:#666;font-size:.9em}
.lesson ul{margin:.4em 0 .2em 1.2em;padding:0} a{color:#0b5cad}
a.colab{float:right;font-size:.8em;font-weight:600;color:#fff;background:#555;border-radius:4px;padding:.15em .5em;
text-decoration:none} a.colab span{color:#f9ab00}
"""
# The repository folder each edition's notebooks are in: what a lesson's "Open in Colab" badge opens.
_COLAB_FOLDER = {"instructor": "notebooks", "student": "student"}
_NAV = ('<nav style="font-family:system-ui,sans-serif;margin:.6em 0;padding:.5em .8em;background:#f3f5f8;'
        'border-radius:6px">{links}</nav>')


# MathJax's entry point relative to a page, with the configuration the package ships (TeX and MathML in,
# HTML-CSS out; nbconvert's own config block sets the $ and $$ delimiters), and its "Safe" extension.
MATHJAX_URL = "mathjax/MathJax.js?config=TeX-AMS-MML_HTMLorMML-full,Safe"


def mathjax_source() -> Path:
    """The MathJax 2 tree of the ``jupyter-server-mathjax`` package (its ``static`` folder)."""
    import jupyter_server_mathjax

    return Path(jupyter_server_mathjax.__file__).parent / "static"


def copy_mathjax(out: Path) -> Path:
    """``out/mathjax``: MathJax without its translations of the menus (2 of its 12 MB)."""
    import shutil

    dest = out / "mathjax"
    shutil.copytree(mathjax_source(), dest, dirs_exist_ok=True, ignore=shutil.ignore_patterns("localization"))
    return dest


def _export(nb_path: Path) -> str:
    import nbformat
    from nbconvert import HTMLExporter

    exporter = HTMLExporter(template_name="lab")
    exporter.mathjax_url = MATHJAX_URL  # the local copy (copy_mathjax): no network
    body, _ = exporter.from_notebook_node(nbformat.read(nb_path, as_version=4))
    # drop every remote <script src=...> / <link href=...> the template may still name
    body = re.sub(r'<script[^>]+src="https?://[^"]*"[^>]*>\s*</script>', "", body)
    body = re.sub(r'<link[^>]+href="https?://[^"]*"[^>]*>', "", body)
    # ... and inline scripts that import from a CDN (the lab template's mermaid loader)
    body = re.sub(r"<script[^>]*>(?:(?!</script>).)*https?://cdn[^<]*?(?:(?!</script>).)*</script>", "", body,
                  flags=re.S)
    return body


def _guide_page(out: Path, notebooks_dir: Path, nav: str) -> Path:
    """``guide.html``: the instructor's guide of ``notebooks_dir``, exported like a lesson (formulas typeset)."""
    import tempfile

    import nbformat

    from ..fileio import atomic_write
    from .guide import guide_markdown

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell(guide_markdown(notebooks_dir))])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "guide.ipynb"
        nbformat.write(nb, path)
        page = _export(path)
    page = re.sub(r"(<body[^>]*>)", lambda m: m.group(1) + nav, page, count=1)
    with atomic_write(out / "guide.html", "w") as f:
        f.write(page)
    return out / "guide.html"


def _decks(out: Path, src: Path, infos: list[dict]) -> list[Path]:
    """``decks/session_N.html`` (m3g_lite.course.decks) for every session of the guide's plans, and ``figures/``: the
    guide page's pictures. Returns the decks, in session order."""
    from .decks import deck_html, write_thumbnails
    from ..fileio import atomic_write
    from .guide import FIGURES, guide_figures
    from .sessions import session_plans

    figures = guide_figures(src)
    write_thumbnails(out / FIGURES, figures)
    plans, lessons = session_plans(src), {i["stem"]: i for i in infos}
    (out / "decks").mkdir(exist_ok=True)
    decks = []
    for ses in plans:
        path = out / "decks" / f"session_{ses.number}.html"
        with atomic_write(path, "w") as f:
            f.write(deck_html(ses, len(plans), lessons, figures, mathjax_url="../" + MATHJAX_URL))
        decks.append(path)
    return decks


def build_site(out_dir, edition: str = "instructor", notebooks_dir=None) -> list[Path]:
    """Write the site; returns the pages written (index first)."""
    from ..fileio import atomic_write

    if edition not in ("instructor", "student"):
        raise ValueError(f"site: edition must be 'instructor' or 'student', got {edition!r}")
    src = Path(notebooks_dir) if notebooks_dir else (NOTEBOOKS if edition == "instructor" else STUDENT)
    paths = sorted(src.glob("*.ipynb"))
    if not paths:
        raise FileNotFoundError(f"site: no notebooks in {src}" + (" (run python -m m3g_lite student-edition)"
                                                                   if edition == "student" else ""))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    copy_mathjax(out)
    infos = [lesson_info(json.loads(p.read_text()), p.stem) for p in paths]
    pages = []
    for k, (p, info) in enumerate(zip(paths, infos)):
        links = ['<a href="index.html">course front page</a>']
        if k:
            links.insert(0, f'<a href="{paths[k - 1].stem}.html">&larr; {html.escape(infos[k - 1]["title"])}</a>')
        if k + 1 < len(paths):
            links.append(f'<a href="{paths[k + 1].stem}.html">{html.escape(infos[k + 1]["title"])} &rarr;</a>')
        nav = _NAV.format(links=" &nbsp;|&nbsp; ".join(links))
        page = _export(p)
        page = re.sub(r"(<body[^>]*>)", lambda m: m.group(1) + nav, page, count=1)
        page = page.replace("</body>", nav + "</body>", 1)
        with atomic_write(out / f"{p.stem}.html", "w") as f:
            f.write(page)
        pages.append(out / f"{p.stem}.html")
    decks = []
    if edition == "instructor":  # the instructor's guide (m3g_lite.course.guide) and one slide deck per session
        decks = _decks(out, src, infos)
        links = ['<a href="index.html">course front page</a>'] + [
            f'<a href="decks/{d.name}">slides of session {k}</a>' for k, d in enumerate(decks, 1)]
        pages.append(_guide_page(out, src, _NAV.format(links=" &nbsp;|&nbsp; ".join(links))))
    cards = []
    for info in infos:
        goals = "".join(f"<li>{md_inline(g)}</li>" for g in info["goals"])
        badge = (f'<a class="colab" href="{html.escape(colab_url(info["stem"], _COLAB_FOLDER[edition]))}">'
                 f'<span>&#9654;</span> Open in Colab</a>')
        cards.append(f'<div class="lesson">{badge}<h2><a href="{info["stem"]}.html">{html.escape(info["title"])}</a></h2>'
                     f'<div class="meta">run time on a 2-core CPU: {html.escape(info["run_time"] or "not measured")}'
                     f' &middot; {info["figures"]} figure{"" if info["figures"] == 1 else "s"} and animations</div><ul>{goals}</ul></div>')
    index = (f'<!doctype html><html><head><meta charset="utf-8"><title>m3g_lite course ({edition} edition)</title>'
             f"<style>{_STYLE}</style></head><body><h1>m3g_lite: multi-granular gesture generation, a course</h1>"
             f'<p class="lead">A reference implementation of M3G (IJCAI 2025) taught in {len(infos)} notebooks: '
             f"motion as data, vector quantization, the multi-granular tokenizer, the token predictor, evaluation. "
             f"This is the <b>{edition} edition</b>"
             + (' (exercise solutions in place; the <a href="guide.html">instructor\'s guide</a>: lesson times, '
                'figures for slides, the mistakes each check catches, the answers to the conceptual questions).'
                if edition == "instructor" else
                " (exercises to solve; each ends with a check).")
             + "</p>" + (f'<p class="meta">Slide decks, one per 90-minute session (the guide\'s session plans; '
                         "arrow keys or a click to move, print for a handout): "
                         + " &middot; ".join(f'<a href="decks/{d.name}">session {k}</a>' for k, d in enumerate(decks, 1))
                         + "</p>" if decks else "")
             + "".join(cards) + "</body></html>\n")
    with atomic_write(out / "index.html", "w") as f:
        f.write(index)
    return [out / "index.html"] + pages
