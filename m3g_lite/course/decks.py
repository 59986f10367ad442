"""The figures worth a slide, shown: thumbnails for the instructor's guide, and one slide deck per session.

A figure is worth a slide when its notebook follows it with a takeaway (``*Takeaway:* ...``, the course's
rule for every figure). :func:`figure_slides` reads each such figure from the executed notebook: its
``##`` section, its takeaway and its image as stored. From them:

* :func:`write_thumbnails` writes the guide's pictures (``docs/figures/``, at most 480 px wide, quantized
  to 128 colours: the guide on GitHub and on the course site shows each figure it recommends);
* :func:`deck_html` makes the slide deck of one teaching session (:func:`m3g_lite.course.sessions.session_plans`):
  a title slide (the notebooks, their learning goals, the session's minutes), for each notebook the
  session starts the paper's equations it teaches (:data:`EQUATIONS`, typeset by MathJax), one slide per
  figure of the session's parts with its takeaway, and a closing slide (the exercises done in class, the
  homework, the cut list).

Design choice: the deck is one HTML file of the project's own (16:9 slides, arrow keys / space / click
to move, ``#N`` in the address opens slide N, printing gives one slide per page: a PDF handout), not
Jupyter's slides export, because that export loads reveal.js from a CDN and no package on PyPI ships
reveal.js to bundle. Nothing in a deck needs the network: images are data URIs, MathJax is the course
site's local copy (``../mathjax/``, :func:`m3g_lite.course.site.copy_mathjax`), the script is the page's own.
"""
from __future__ import annotations

import base64
import html
import io
import re
from pathlib import Path
from typing import NamedTuple

__all__ = ["FigureSlide", "figure_slides", "figure_file", "write_thumbnails", "EQUATIONS", "md_inline",
           "deck_html", "THUMB_WIDTH"]

THUMB_WIDTH = 480   # px: the guide's pictures (a slide uses the full stored figure)
THUMB_COLOURS = 128  # palette of a thumbnail: matplotlib figures have few colours, so PNGs of ~10-40 kB


class FigureSlide(NamedTuple):
    stem: str        # the notebook, e.g. "04_multi_granular_tokens"
    number: int      # 1, 2, ... in the notebook's order (the guide's numbering)
    section: str     # the ## section it sits in ("introduction" before the first)
    takeaway: str    # the takeaway's own paragraph, Markdown, without "*Takeaway:*"
    mime: str        # "image/png" or "image/gif"
    data: bytes      # the image as the executed notebook stores it


def _text(cell) -> str:
    return "".join(cell["source"])


def figure_slides(nb: dict, stem: str) -> list[FigureSlide]:
    """Every figure of an executed notebook that a takeaway follows, in order (a cell's last image)."""
    cells, section, out = nb["cells"], "introduction", []
    for k, c in enumerate(cells):
        if c["cell_type"] == "markdown":
            heads = [line[3:].strip() for line in _text(c).splitlines() if line.startswith("## ")]
            section = heads[-1] if heads else section
            continue
        images = [(m, o["data"][m]) for o in c.get("outputs", []) for m in ("image/png", "image/gif")
                  if m in o.get("data", {})]
        after = _text(cells[k + 1]) if k + 1 < len(cells) and cells[k + 1]["cell_type"] == "markdown" else ""
        if images and after.lstrip().startswith("*Takeaway:*"):
            first = after.lstrip().split("\n\n", 1)[0]  # the takeaway's own paragraph, not what follows it
            mime, b64 = images[-1]
            out.append(FigureSlide(stem, len(out) + 1, section, " ".join(first.split())[len("*Takeaway:*"):].strip(),
                                   mime, base64.b64decode(b64 if isinstance(b64, str) else "".join(b64))))
    return out


def figure_file(fig: FigureSlide) -> str:
    """The thumbnail's file name, e.g. ``04_multi_granular_tokens_3.png``."""
    return f"{fig.stem}_{fig.number}.png"


def _thumbnail(data: bytes) -> bytes:
    from PIL import Image

    im = Image.open(io.BytesIO(data))
    im.seek(0)  # an animation: its first frame
    im = im.convert("RGB")
    if im.width > THUMB_WIDTH:
        im = im.resize((THUMB_WIDTH, round(im.height * THUMB_WIDTH / im.width)), Image.LANCZOS)
    buf = io.BytesIO()
    im.quantize(THUMB_COLOURS).save(buf, "PNG", optimize=True)
    return buf.getvalue()


def write_thumbnails(folder, figures: list[FigureSlide]) -> list[Path]:
    """The thumbnail of each figure in ``folder`` (each written whole); other PNGs there are removed, so the
    folder holds exactly the guide's pictures. Returns the files, in the figures' order."""
    from ..fileio import atomic_write

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    keep = []
    for fig in figures:
        path = folder / figure_file(fig)
        with atomic_write(path, "wb") as f:
            f.write(_thumbnail(fig.data))
        keep.append(path)
    for old in folder.glob("*.png"):
        if old not in keep:
            old.unlink()
    return keep


# The paper's equations each notebook teaches (M3G, IJCAI 2025; numbered as in the paper), transcribed for
# MathJax, with what the course calls each. Eq. 4: the paper writes the looked-up vector as z_k; z_{q_k}
# (the code the token names) is what it means. The evaluation's metrics are the field's (EMAGE's evaluation;
# FGD is the Frechet distance of Heusel et al. 2017), not equations of the paper.
EQUATIONS: dict[str, list[tuple[str, str]]] = {
    "02_vector_quantization": [
        ("Eq. 1: encode, quantize, look up, decode",
         r"\mathbf{f} = \mathcal{E}(\mathbf{g}),\quad \mathbf{q} = \mathcal{Q}(\mathbf{f}),\quad "
         r"\hat{\mathbf{f}} = \mathrm{lookup}(Z, \mathbf{q}),\quad \hat{\mathbf{g}} = \mathcal{D}(\hat{\mathbf{f}})"),
        ("Eq. 4: the nearest code, and its vector",
         r"q_k = \arg\min_{j} \lVert z_j - f_k \rVert_2, \qquad \hat{f}_k = \mathrm{lookup}(Z, q_k) = z_{q_k}"),
        ("the distance as one matrix product (notebook 02)",
         r"\lVert z - c \rVert^2 = \lVert z \rVert^2 - 2\, z \cdot c + \lVert c \rVert^2")],
    "03_vqvae_tokenizer": [
        ("Eq. 7: the tokenizer's loss (sg: stop-gradient)",
         r"\begin{aligned}\mathcal{L} = {} & \mathcal{L}_{rec}(\mathbf{g}, \hat{\mathbf{g}}) + "
         r"\mathcal{L}_{vel}(\mathbf{g}', \hat{\mathbf{g}}') + \mathcal{L}_{acc}(\mathbf{g}'', \hat{\mathbf{g}}'') \\ "
         r"& + \lVert \mathrm{sg}[\mathbf{F}] - \hat{\mathbf{F}} \rVert_2^2 + "
         r"\lVert \mathbf{F} - \mathrm{sg}[\hat{\mathbf{F}}] \rVert_2^2\end{aligned}")],
    "04_multi_granular_tokens": [
        ("Eq. 2: one encoder per granularity",
         r"\mathbf{F} = [\mathbf{f}_1, \dots, \mathbf{f}_n] = [\mathrm{TCN}_1(\mathbf{g}), \dots, "
         r"\mathrm{TCN}_n(\mathbf{g})], \qquad \mathbf{f}_i \in \mathbb{R}^{(T / 2^i) \times d}"),
        ("Eq. 3: every series against one codebook",
         r"\mathbf{Q} = [\mathbf{q}_1, \dots, \mathbf{q}_n] = \mathcal{Q}(\mathbf{F}), \qquad "
         r"\hat{\mathbf{F}} = \mathrm{lookup}(Z, \mathbf{Q})"),
        ("Eq. 5: the decoders' outputs add up",
         r"\hat{\mathbf{g}} = \sum_{i=1}^{n} \mathrm{TransTCN}_i(\hat{\mathbf{f}}_i)"),
        ("Eq. 6: the scaled convolution (ks: kernel size)",
         r"\mathbf{r} = \mathrm{Conv}(\mathbf{f}, ks, s, p) \,/\, ks")],
    "05_audio_and_text_features": [
        ("Eq. 8: audio and text fused, per frame",
         r"\alpha = \mathrm{Softmax}\big(\mathrm{MLP}(\mathbf{r}_{1:T}, \mathbf{c}_{1:T})\big), \qquad "
         r"\mathbf{f}_{1:T} = \alpha\, \mathbf{r}_{1:T} + (1 - \alpha)\, \mathbf{c}_{1:T}")],
    "06_token_predictor": [
        ("Eq. 9: the face and body streams",
         r"\begin{aligned}\mathbf{h}_{face} &= \mathrm{MLP}(\mathbf{f}_{face} \oplus \mathbf{p}_f) \\ "
         r"\mathbf{h}_{hints} &= \mathrm{SAN}(\bar{\mathbf{g}} + \mathbf{p}_t) \\ "
         r"\mathbf{h}_{body} &= \mathbf{h}_{hints} + \mathrm{TCAT}(\mathbf{h}_{hints} \oplus \mathbf{p}_t, "
         r"\mathbf{f}_{body})\end{aligned}"),
        ("Eq. 11-12: two multi-granular views of a part",
         r"(\mathbf{h}_{mean})_i = \big[\sigma(\mathbf{h}_{[0, 2^i - 1]}), \dots\big], \qquad "
         r"\mathbf{H}_{tcn} = [\mathrm{TCN}_0(\mathbf{h}), \dots, \mathrm{TCN}_{n-1}(\mathbf{h})]"),
        ("Eq. 13-14: the latents, regressed",
         r"\hat{\mathbf{H}}_{rec} = \mathrm{MLP}\big(\mathrm{TCAT}(\mathbf{H}_{mean}, \mathbf{H}_{tcn})\big), \qquad "
         r"\mathcal{L}_{rec} = \mathrm{MSE}(\hat{\mathbf{H}}_{rec}, \hat{\mathbf{F}})"),
        ("Eq. 15: the parts hear the full body",
         r"\mathbf{H}_{full} = \mathbf{H}^{upper}_{tcn} + \mathbf{H}^{hands}_{tcn} + \mathbf{H}^{lower}_{tcn}, \qquad "
         r"\tilde{\mathbf{H}} = \mathrm{TCAT}(\mathbf{H}_{mean}, \mathbf{H}_{full})"),
        ("Eq. 16-17: tokens coarse to fine, and their loss",
         r"\hat{\mathbf{q}}_i = \mathrm{MLP}(\tilde{\mathbf{h}}_i + \hat{\mathbf{q}}_{i+1}),\ i \in [0, n-2], \qquad "
         r"\mathcal{L}_{cls} = \mathrm{CE}(\hat{\mathbf{Q}}, \mathbf{Q})")],
    "07_evaluation": [
        ("FGD: the Frechet distance of motion features (real r, generated g)",
         r"\mathrm{FGD} = \lVert \mu_r - \mu_g \rVert^2 + \mathrm{Tr}\big(\Sigma_r + \Sigma_g - "
         r"2 (\Sigma_r \Sigma_g)^{1/2}\big)"),
        ("BC: audio onsets a near motion beats (13 upper-body joints j, sigma = 0.3 s)",
         r"\mathrm{BC} = \frac{1}{|J|} \sum_{j \in J} \frac{1}{|A|} \sum_{a \in A} "
         r"\exp\Big(-\frac{\min_{b \in B_j} (a - b)^2}{2 \sigma^2}\Big)")],
}
PER_SLIDE = 3  # equations on one slide


def md_inline(s: str) -> str:
    """A line of Markdown -> HTML: backticks, bold and italics (the rest escaped; $...$ left to MathJax)."""
    s = html.escape(s, quote=False)
    s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
    s = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", s)
    return re.sub(r"(?<![*\w])\*([^*\s][^*]*?)\*(?![*\w])", r"<i>\1</i>", s)


_STYLE = """
html,body{margin:0;height:100%;background:#fff}
body{font-family:'DejaVu Sans',system-ui,sans-serif;color:#222}
.slide{position:absolute;inset:0;box-sizing:border-box;padding:4vh 5vw 3vh;display:flex;flex-direction:column;
visibility:hidden;overflow:hidden}
.slide.on{visibility:visible}
h1{font-size:5vh;margin:0 0 1.5vh;color:#0b3d6e} h2{font-size:3vh;margin:0 0 2vh;color:#555;font-weight:normal}
.slide ul{font-size:2.6vh;line-height:1.35;margin:.5vh 0}
.fig{flex:1;min-height:0;display:flex;justify-content:center;align-items:center}
.fig img{width:100%;height:100%;object-fit:contain}
.take{font-size:2.5vh;line-height:1.35;margin:1.5vh 0 0}
.eq{margin:1.5vh 0} .eq .label{font-size:2.3vh;color:#555} .eq .tex{font-size:2.6vh}
.foot{margin-top:auto;padding-top:1vh;font-size:1.7vh;color:#888;display:flex;justify-content:space-between}
code{font-size:90%;background:#f3f5f8;padding:0 .2em}
@media print{@page{size:1280px 720px;margin:0} .slide{position:relative;visibility:visible;width:1280px;
height:720px;page-break-after:always}}
"""
# the page's own navigation: arrows, space, PageUp/Down, Home/End, a click (left third: back), #N opens slide N
_SCRIPT = """
(function () {
  var s = document.querySelectorAll('.slide'), i = 0;
  function show(n) {
    i = Math.max(0, Math.min(s.length - 1, n));
    s.forEach(function (e, k) { e.classList.toggle('on', k === i); });
    try { history.replaceState(null, '', '#' + (i + 1)); } catch (e) {}
  }
  document.addEventListener('keydown', function (e) {
    if (['ArrowRight', 'ArrowDown', 'PageDown', ' '].indexOf(e.key) >= 0) { show(i + 1); e.preventDefault(); }
    else if (['ArrowLeft', 'ArrowUp', 'PageUp'].indexOf(e.key) >= 0) { show(i - 1); e.preventDefault(); }
    else if (e.key === 'Home') show(0); else if (e.key === 'End') show(s.length - 1);
  });
  document.addEventListener('click', function (e) { show(e.clientX > innerWidth / 3 ? i + 1 : i - 1); });
  window.addEventListener('hashchange', function () { show((parseInt(location.hash.slice(1)) || 1) - 1); });
  show((parseInt(location.hash.slice(1)) || 1) - 1);
})();
"""
# the STIX-Web fonts: the only ones jupyter-server-mathjax ships (MathJax's default TeX fonts are not there)
_MATHJAX_CONFIG = ("MathJax.Hub.Config({tex2jax:{inlineMath:[['$','$']],displayMath:[['$$','$$']],"
                   "processEscapes:true},'HTML-CSS':{availableFonts:[],preferredFont:null,webFont:'STIX-Web',"
                   "imageFont:null},showMathMenu:false,messageStyle:'none'});")


def _slide(title: str, body: str, foot: str, sub: str = "") -> str:
    return (f'<section class="slide"><h1>{title}</h1>' + (f"<h2>{sub}</h2>" if sub else "") + body
            + f'<div class="foot">{foot}</div></section>')


def deck_html(session, n_sessions: int, lessons: dict[str, dict], figures: list[FigureSlide],
              mathjax_url: str = "../mathjax/MathJax.js?config=TeX-AMS-MML_HTMLorMML-full,Safe") -> str:
    """The deck of one session (a :class:`m3g_lite.course.sessions.Session`). ``lessons``: stem -> its title and goals
    (:func:`m3g_lite.course.guide.lesson_info`); ``figures``: the course's figure slides (those of the session's
    parts are used); ``mathjax_url``: where MathJax is, relative to the deck."""
    stems = list(dict.fromkeys(q.stem for q in session.parts))
    parts = {(q.stem, q.section) for q in session.parts}
    started = {q.stem for q in session.parts if q.section == "introduction"}
    name = f"Session {session.number} of {n_sessions}"
    slides = [("title", "m3g_lite · " + name,
               "<ul>" + "".join(f"<li>{md_inline(lessons[s]['title'])}</li>" for s in stems) + "</ul>"
               + ("<h2>Goals</h2><ul>" + "".join(f"<li>{md_inline(g)}</li>" for _, g in session.goals) + "</ul>"
                  if session.goals else ""), f"about {session.minutes:.0f} min")]
    for stem in stems:
        eqs = EQUATIONS.get(stem, []) if stem in started else []
        for k in range(0, len(eqs), PER_SLIDE):
            body = "".join(f'<div class="eq"><div class="label">{html.escape(label)}</div>'
                           f'<div class="tex">$${html.escape(tex, quote=False)}$$</div></div>'
                           for label, tex in eqs[k:k + PER_SLIDE])
            slides.append(("equations", md_inline(lessons[stem]["title"]), body, "the paper's equations"))
        for fig in (f for f in figures if f.stem == stem and (f.stem, f.section) in parts):
            src = f"data:{fig.mime};base64,{base64.b64encode(fig.data).decode()}"
            slides.append(("figure", md_inline(lessons[stem]["title"]),
                           f'<div class="fig"><img alt="{html.escape(fig.section)}, figure {fig.number}" src="{src}">'
                           f'</div><p class="take"><b>Takeaway:</b> {md_inline(fig.takeaway)}</p>', fig.section))
    in_class = [f"{q.stem.split('_')[0]} · {e.kind.lower()} exercise {e.number}: {md_inline(e.title)}"
                for q in session.parts for e in q.in_class]
    homework = [f"{q.stem.split('_')[0]} · exercise {e.number}: {md_inline(e.title)}"
                for q in session.parts for e in q.homework]
    cut = [f"{q.stem.split('_')[0]} · {md_inline(q.section)} ({q.class_min:.0f} min)" for q in session.cut]
    body = "".join(f"<h2>{head}</h2><ul>" + "".join(f"<li>{x}</li>" for x in items) + "</ul>"
                   for head, items in (("In class", in_class), ("Homework", homework), ("If time runs short, cut", cut))
                   if items)
    slides.append(("close", "Exercises and homework", body or "<ul><li>no exercises in this session</li></ul>", ""))
    pages = [_slide(title, body, f"<span>{name}</span><span>{k} / {len(slides)}</span>", html.escape(sub))
             for k, (_, title, body, sub) in enumerate(slides, 1)]
    return ("<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>m3g_lite · {name}</title><style>{_STYLE}</style>"
            f'<script type="text/x-mathjax-config">{_MATHJAX_CONFIG}</script>'
            f'<script src="{html.escape(mathjax_url)}"></script></head><body>'
            + "".join(pages) + f"<script>{_SCRIPT}</script></body></html>\n")
