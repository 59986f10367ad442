"""Looking inside multi-granular tokens: timelines per granularity, and an explorer widget (notebook 04).

:func:`plot_token_timelines` draws, for one part of one clip, a row per
granularity with each token as a bar of 2^i frames, coloured by token id and
drawn under the gesture annotations, so one sees which series changes with
beats and which with phrases. :class:`TokenizerExplorer` lets a student pick a
tokenizer (number of granularities), a clip and which granularities to decode,
and shows the tokens and the reconstruction next to the original.
"""
from __future__ import annotations

import numpy as np

__all__ = ["plot_token_timelines", "token_change_rates", "TokenizerExplorer"]


def token_change_rates(tokens: list, sizes, fps: int = 30) -> list[float]:
    """Changes per second of each granularity's token series (a new token id = a change)."""
    out = []
    for seq, s in zip(tokens, sizes):
        seq = np.asarray(seq)
        seconds = len(seq) * s / fps
        out.append(float((np.diff(seq) != 0).sum() / seconds) if seconds > 0 else 0.0)
    return out


def plot_token_timelines(tokens: list, sizes, annotations=None, part: str = "upper", fps: int = 30,
                         n_frames: int | None = None, title: str | None = None):
    """One row per granularity: token i covers frames [i 2^g, (i+1) 2^g), coloured by id; annotations below."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import hsv_to_rgb

    from .viz import PART_COLORS

    rows = len(tokens) + (1 if annotations else 0)
    fig, ax = plt.subplots(figsize=(10, 0.55 * rows + 1.2))
    for r, (seq, s) in enumerate(zip(tokens, sizes)):
        seq = np.asarray(seq)
        # a fixed pseudo-random hue per token id, so equal tokens look equal in every row
        hues = (seq * 0.61803398875) % 1.0
        colors = hsv_to_rgb(np.stack([hues, np.full_like(hues, 0.55), np.full_like(hues, 0.9)], -1))
        ax.broken_barh([(i * s / fps, s / fps) for i in range(len(seq))], (r - 0.4, 0.8), facecolors=colors,
                       edgecolor="white", linewidth=0.3)
    labels = [f"{s} frame{'s' if s > 1 else ''}/token" for s in sizes]
    if annotations:
        r = len(tokens)
        mine = [a for a in annotations if a["part"] == part and not a["label"].startswith("hand_")]
        for a in mine:
            ax.broken_barh([(a["start"] / fps, (a["end"] - a["start"]) / fps)], (r - 0.4, 0.8),
                           facecolors=PART_COLORS.get(part, "grey"), alpha=0.5, edgecolor="k", linewidth=0.3)
            ax.text((a["start"] + a["end"]) / 2 / fps, r, a["label"], ha="center", va="center", fontsize=6, clip_on=True)
        labels.append(f"{part} gestures")
    ax.set_yticks(range(rows), labels)
    if n_frames:
        ax.set_xlim(0, n_frames / fps)
    ax.set_xlabel("time (s)")
    ax.set_title(title or f"{part} tokens per granularity (colour = token id)")
    fig.tight_layout()
    return fig


def plot_freeze_by_level(report, parts, levels=("beat", "word", "phrase", "posture")):
    """Bars of :func:`m3g_lite.granularity.freeze_effect`'s error ratios: one panel per part, one group per
    gesture level, one bar per frozen series (frames per token). A bar above 1 means that series carried
    information about the frames of that level."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(parts), figsize=(4.2 * len(parts), 2.8), sharey=True, squeeze=False)
    for ax, part in zip(axes[0], parts):
        rows = [r for r in report.rows if r.part == part]
        shown = [lv for lv in levels if any(np.isfinite(r.by_level.get(lv, np.nan)) for r in rows)]
        width = 0.8 / max(len(rows), 1)
        for k, r in enumerate(rows):
            ys = [r.by_level.get(lv, np.nan) for lv in shown]
            ax.bar(np.arange(len(shown)) + (k - (len(rows) - 1) / 2) * width, ys, width,
                   label=f"{r.frames_per_token} frame{'s' if r.frames_per_token > 1 else ''}")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xticks(np.arange(len(shown)), shown)
        ax.set(title=f"{part}: one series frozen", ylabel="JRMSE frozen / real" if ax is axes[0][0] else None)
    axes[0][-1].legend(title="frozen series", fontsize=7, title_fontsize=7)
    fig.tight_layout()
    return fig


ALL = -1  # the explorer's "decode every series" choice


class TokenizerExplorer:
    """Pick a tokenizer, a clip and the granularities to decode; see tokens and reconstruction.

    ``tokenizers``: {name: PartTokenizers} (e.g. {"VQ-VAE (G=1)": vq, "MGVQ-VAE (G=4)": mg});
    ``clips``: {clip id: Motion}; ``annotations``: {clip id: list of annotation dicts} (optional).
    Widget output is not text: mark its cell ``# NBVAL_IGNORE_OUTPUT``.
    """

    def __init__(self, tokenizers: dict, clips: dict, annotations: dict | None = None, part: str = "upper",
                 seconds: float = 4.0):
        import ipywidgets as W

        self.tokenizers, self.clips, self.annotations = tokenizers, clips, annotations or {}
        self.part, self.frames = part, int(seconds * 30)
        self.tok_w = W.Dropdown(options=list(tokenizers), description="tokenizer")
        self.clip_w = W.Dropdown(options=list(clips), description="clip")
        self.only_w = W.Dropdown(description="decode")
        self.out = W.Output()
        self._set_only_options()
        self.tok_w.observe(lambda _: (self._set_only_options(), self.update()), names="value")
        for w in (self.clip_w, self.only_w):
            w.observe(lambda _: self.update(), names="value")
        self.widget = W.VBox([W.HBox([self.tok_w, self.clip_w, self.only_w]), self.out])
        self.update()

    def _set_only_options(self):
        tok = self.tokenizers[self.tok_w.value]
        sizes = tok[self.part].config.sizes
        # ALL, not None, for "every series": to an ipywidgets Dropdown None means "nothing selected", and the
        # browser then shows an empty box (found by the JupyterLab test, tests/test_lab.py)
        self.only_w.options = [("all granularities (sum)", ALL)] + [(f"only {s} frame/token", i) for i, s in enumerate(sizes)]
        self.only_w.value = ALL

    def update(self):
        import matplotlib.pyplot as plt

        from .metrics import jrmse
        from .render import render_side_by_side

        tok = self.tokenizers[self.tok_w.value]
        motion = self.clips[self.clip_w.value].slice(0, self.frames)
        tokens = tok.encode_motion(motion)
        only = None if self.only_w.value == ALL else self.only_w.value
        recon = tok.decode_tokens(tokens, only=only, start_trans=motion.trans[0], betas=motion.betas)
        notes = [a for a in self.annotations.get(self.clip_w.value, []) if a["start"] < self.frames]
        # what is on screen, as numbers (tests and curious students read these)
        self.shown = {"tokens": [len(t) for t in tokens[self.part]], "frames": len(recon),
                      "jrmse": jrmse(motion, recon, self.part), "only": only}
        self.out.clear_output(wait=True)
        with self.out:
            sizes = tok[self.part].config.sizes
            fig = plot_token_timelines([t.numpy() for t in tokens[self.part]], sizes, notes, self.part,
                                       n_frames=self.frames)
            plt.show()
            mid = len(motion) // 2
            still = render_side_by_side([motion.slice(mid, mid + 1), recon.slice(mid, mid + 1)],
                                        labels=["original", "reconstruction"])[0]
            fig2, ax = plt.subplots(figsize=(6, 2.6))
            ax.imshow(still)
            ax.axis("off")
            ax.set_title(f"middle frame; {self.part} JRMSE {self.shown['jrmse']:.2e}")
            plt.show()
            plt.close(fig)
            plt.close(fig2)

    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)
