"""A map of M3G's token predictor, drawn from the model itself.

:func:`trace` runs one forward pass of an :class:`~m3g_lite.bundle.M3G` (and its target computation)
with a forward hook on every block of :data:`BLOCKS`, and records what each block received and
returned: the shapes on the map are measured, not typed in, so the map follows the configuration (a
switched-off block, another G or width). :func:`draw` lays the blocks out in the order the data flows
(rows: the paper's equations, top to bottom; columns: the face stream, the body stream, the three body
parts) and colours each by the object that owns it:

* :class:`~m3g_lite.bundle.M3G` is the bundle: it owns the three below, computes the targets and
  the losses, and is what a checkpoint holds;
* :class:`~m3g_lite.predictor.TokenPredictor` (``M3G.predictor``): Eq. 8-10, shared by every part;
* ``_PartBranch`` (``TokenPredictor.branches[part]``): Eq. 11-16, one per part;
* :class:`~m3g_lite.part_tokenizers.PartTokenizers` (``M3G.tokenizers``, frozen): the tokens Q and codes F^
  that the heads are trained to predict (Eq. 2-4).

Shapes: B batch, T frames, T' = T padded to a multiple of 2^(G-1), G granularities.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import torch

__all__ = ["BLOCKS", "Block", "Traced", "trace", "draw", "OWNER_COLORS", "OWNER_NAMES"]

COLUMNS = ("face", "body", "upper", "hands", "lower")


class Block(NamedTuple):
    path: str       # module path inside M3G ("{p}" = each part of the column)
    label: str      # what it computes, in the paper's symbols
    eq: str         # the paper's equation
    row: int        # top to bottom: the order the data flows
    column: str     # one of COLUMNS, or "parts" (one box per part that has it)


# Every module of the forward pass that carries an equation. Eq. 11 (mean pooling) has no weights and
# so no module: its output is what each part's Eq. 13 TCAT reads next to the TCN view.
BLOCKS: tuple[Block, ...] = (
    Block("predictor.fusion_face", "Fusion_face(r, c)", "Eq. 8", 1, "face"),
    Block("predictor.fusion_body", "Fusion_body(r, c)", "Eq. 8", 1, "body"),
    Block("predictor.face_in", "h_face = MLP(f_face (+) p_f)", "Eq. 9", 2, "face"),
    Block("predictor.hint_in", "hints g (first 8 frames) -> h", "Eq. 9", 2, "body"),
    Block("predictor.san", "h_hints = SAN(. + p_t)", "Eq. 9", 3, "body"),
    Block("predictor.body_in", "f_body (+) p_f -> h", "Eq. 9", 4, "body"),
    Block("predictor.body_tcat", "h_body = h_hints + TCAT(h_hints, f_body)", "Eq. 9", 5, "body"),
    Block("predictor.part_proj.{p}", "h_part = MLP_part(h_body)", "Eq. 10", 6, "parts"),
    Block("predictor.part_proj.shared", "h_part = MLP(h_body), shared", "Eq. 10 (ablated)", 6, "parts"),
    Block("predictor.branches.{p}.tcn", "H_tcn = [TCN_i(h)]_i  (H_mean: pooling)", "Eq. 11-12", 7, "parts"),
    Block("predictor.branches.{p}.view_tcat", "TCAT(H_mean, H_tcn)", "Eq. 13", 8, "parts"),
    Block("predictor.branches.{p}.latent_head", "H_rec = MLP(.) ~ F^", "Eq. 13-14", 9, "parts"),
    Block("predictor.branches.{p}.full_tcat", "TCAT(H_mean, H_full)", "Eq. 15", 10, "parts"),
    Block("predictor.branches.{p}.heads", "q_i = MLP(h~_i + q_{i+1}), coarse to fine", "Eq. 16-17", 11, "parts"),
    # the targets: the frozen tokenizers encode the ground-truth motion (what CE and MSE compare with)
    Block("tokenizers.tokenizers.{p}", "targets: motion -> tokens Q, codes F^", "Eq. 2-4, 14, 17", 12, "parts"),
)

OWNER_COLORS = {"TokenPredictor": "#BFD7EA", "_PartBranch": "#C8E6C9", "PartTokenizers": "#F2D7A6"}
OWNER_NAMES = {"TokenPredictor": "M3G.predictor (TokenPredictor)",
               "_PartBranch": "M3G.predictor.branches[part] (_PartBranch)",
               "PartTokenizers": "M3G.tokenizers (PartTokenizers, frozen)"}


class Traced(NamedTuple):
    block: Block
    path: str       # the module path with the part filled in
    column: str     # where it is drawn: face, body, upper, hands, lower
    owner: str      # the class that owns the module (OWNER_COLORS)
    inputs: str     # shapes received, e.g. "4x64x2, 4x64x300"
    output: str     # shapes returned


def _shapes(x) -> str:
    """Shapes of whatever a module received or returned: tensors, lists of them, named tuples."""
    if isinstance(x, torch.Tensor):
        return "x".join(str(n) for n in x.shape)
    if hasattr(x, "_fields"):  # a NamedTuple: its first field is the result (e.g. Fusion's .fused)
        return _shapes(x[0])
    if isinstance(x, (list, tuple)):
        parts = [_shapes(v) for v in x if isinstance(v, (torch.Tensor, list, tuple)) or hasattr(v, "_fields")]
        if len(parts) > 3 and isinstance(x, list):  # G series: first and last
            return f"[{parts[0]} .. {parts[-1]}]"
        return ", ".join(p for p in parts if p)
    if isinstance(x, Mapping):
        return _shapes(next(iter(x.values())))
    return ""


def _owner(path: str) -> str:
    if path.startswith("tokenizers"):
        return "PartTokenizers"
    if path.startswith("predictor.branches."):
        return "_PartBranch"
    return "TokenPredictor" if path.startswith("predictor.") else "M3G"


def trace(model, batch: Mapping[str, torch.Tensor]) -> list[Traced]:
    """One forward pass of ``model`` (an M3G) on ``batch`` and its targets, every block of :data:`BLOCKS`
    hooked: what each received and returned, in flow order. Blocks the configuration does not have are
    left out; the model's weights and mode are unchanged."""
    parts = model.config.predictor.parts
    found: dict[str, tuple[Block, str]] = {}
    modules = dict(model.named_modules())
    for b in BLOCKS:
        for p in (parts if "{p}" in b.path else [None]):
            path = b.path.format(p=p)
            if path in modules:
                column = p if p is not None else b.column
                if b.column == "parts" and p is None:  # the shared Eq. 10 MLP: drawn in the body column
                    column = "body"
                found[path] = (b, column)
    seen: dict[str, Traced] = {}
    hooks = []
    for path, (b, column) in found.items():
        def hook(module, args, out, path=path, b=b, column=column):
            if path not in seen:  # the first call: a module may run once per series
                seen[path] = Traced(b, path, column, _owner(path), _shapes(args), _shapes(out))
        m = modules[path]
        if path.startswith("tokenizers."):  # the tokenizers run encode(), not forward(): hook every encoder
            got: list = []

            def enc_hook(mod, args, out, path=path, b=b, column=column, got=got, n=len(m.encoders)):
                got.append(_shapes(out))
                if len(got) == n:  # the G series' latents, each quantised to one token per row
                    shapes = [g.rsplit("x", 1)[0] for g in got]
                    seen.setdefault(path, Traced(b, path, column, "PartTokenizers", _shapes(args),
                                                 f"[{shapes[0]} .. {shapes[-1]}] tokens"))
            hooks += [e.register_forward_hook(enc_hook) for e in m.encoders]
        else:
            hooks.append(m.register_forward_hook(hook))
    was_training = model.training
    try:
        model.eval()
        with torch.no_grad():
            model(batch)
            model.targets(batch["features"])
    finally:
        for h in hooks:
            h.remove()
        model.train(was_training)
    order = {b: i for i, b in enumerate(BLOCKS)}
    col = {c: i for i, c in enumerate(COLUMNS)}
    return sorted(seen.values(), key=lambda t: (t.block.row, col[t.column], order[t.block]))


def draw(traced: list[Traced], ax=None, title: str | None = None):
    """The map: one box per traced block (label, equation, owner, input -> output shapes), arrows in the
    order the data flows. Returns the matplotlib figure."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch, Patch

    rows = sorted({t.block.row for t in traced})
    y_of = {r: -i for i, r in enumerate(rows)}
    x_of = {c: i * 1.0 for i, c in enumerate(COLUMNS)}
    if ax is None:
        fig, ax = plt.subplots(figsize=(15, 1.05 * len(rows) + 1.2))
    else:
        fig = ax.figure
    w, h = 0.94, 0.8
    centre = {}
    for t in traced:
        x, y = x_of[t.column], y_of[t.block.row]
        centre[t.path] = (x, y)
        ax.add_patch(FancyBboxPatch((x - w / 2, y - h / 2), w, h, boxstyle="round,pad=0.01,rounding_size=0.05",
                                    fc=OWNER_COLORS[t.owner], ec="#555555", lw=0.8))
        ax.text(x, y + 0.25, t.block.label, ha="center", va="center", fontsize=6.6, weight="bold")
        ax.text(x, y + 0.07, f"{t.block.eq}   [{t.path.split('.')[-1]}]", ha="center", va="center", fontsize=6.3)
        ax.text(x, y - 0.1, f"in  {t.inputs}", ha="center", va="center", fontsize=5.8, family="monospace")
        ax.text(x, y - 0.26, f"out {t.output}", ha="center", va="center", fontsize=5.8, family="monospace")
    # Arrows: each box to the next one down its column, and h_body to every part's Eq. 10 MLP.
    by_col: dict[str, list[Traced]] = {}
    for t in traced:
        if t.owner != "PartTokenizers":
            by_col.setdefault(t.column, []).append(t)
    body_out = next((t for t in traced if t.path == "predictor.body_tcat"), None)
    arrow = dict(arrowstyle="-|>", color="#444444", lw=0.7, shrinkA=0, shrinkB=0)
    for col, ts in by_col.items():
        for a, b in zip(ts, ts[1:]):
            (xa, ya), (xb, yb) = centre[a.path], centre[b.path]
            ax.annotate("", (xb, yb + h / 2), (xa, ya - h / 2), arrowprops=arrow)
    if body_out is not None:
        for t in traced:
            if t.block.row == 6 and t.column != "body":
                (xa, ya), (xb, yb) = centre[body_out.path], centre[t.path]
                ax.annotate("", (xb, yb + h / 2), (xa, ya - h / 2), arrowprops=arrow)
    heads = {t.column: t for t in traced if t.path.endswith(".heads")}
    for t in traced:  # the targets the heads are trained toward: dashed, upwards
        if t.owner == "PartTokenizers" and t.column in heads:
            (xa, ya), (xb, yb) = centre[t.path], centre[heads[t.column].path]
            ax.annotate("", (xb, yb - h / 2), (xa, ya + h / 2),
                        arrowprops=dict(arrow, linestyle="--", color="#B07020"))
    for col in COLUMNS:
        ax.text(x_of[col], 0.62, col, ha="center", va="bottom", fontsize=9, weight="bold")
    ax.legend(handles=[Patch(fc=c, ec="#555555", label=OWNER_NAMES[k]) for k, c in OWNER_COLORS.items()],
              loc="lower center", bbox_to_anchor=(0.5, -0.02 - 0.3 / len(rows)), ncol=4, fontsize=7, frameon=False)
    ax.set_xlim(-0.55, len(COLUMNS) - 0.45)
    ax.set_ylim(y_of[rows[-1]] - 0.75, 0.95)
    ax.axis("off")
    if title:
        ax.set_title(title, fontsize=10)
    return fig
