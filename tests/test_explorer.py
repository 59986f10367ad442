"""Token timelines and the tokenizer explorer (notebook 04)."""

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from m3g_lite.stage1 import variant_config
from m3g_lite.explorer import TokenizerExplorer, plot_token_timelines, token_change_rates
from m3g_lite.motion import Motion
from m3g_lite.part_tokenizers import PartTokenizers


def test_change_rates_count_new_tokens_per_second():
    # 30 frames of size-1 tokens with 3 changes = 3 per second; size-2 series of 15 tokens, 0 changes.
    assert token_change_rates([[0] * 10 + [1] * 10 + [2] * 5 + [3] * 5, [7] * 15], (1, 2)) == [3.0, 0.0]


def test_timeline_has_a_row_per_granularity_and_annotations():
    fig = plot_token_timelines([np.arange(16), np.arange(8)], (1, 2),
                               [{"label": "beat", "part": "upper", "start": 2, "end": 8}], "upper", n_frames=16)
    labels = [t.get_text() for t in fig.axes[0].get_yticklabels()]
    assert labels == ["1 frame/token", "2 frames/token", "upper gestures"]


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_explorer_builds_and_switches(monkeypatch):
    monkeypatch.setenv("M3G_LITE_RENDERER", "matplotlib")
    toks = {f"G={g}": PartTokenizers(lambda p, g=g: variant_config("mgvqvae", p, g, hidden=8, latent_dim=8,
                                                                   codebook_size=16), parts=("upper",))
            for g in (1, 3)}
    rng = np.random.default_rng(0)
    clips = {"a": Motion(rng.normal(0, 0.1, (40, 55, 3)), np.zeros((40, 100)), np.zeros((40, 3)))}
    ex = TokenizerExplorer(toks, clips, seconds=1.0)
    ex.tok_w.value = "G=3"
    assert [v for _, v in ex.only_w.options] == [-1, 0, 1, 2] and ex.only_w.value == -1  # -1: all (None: empty box)
    assert ex.only_w.label == "all granularities (sum)"
    full = ex.shown
    assert full["tokens"] == [30, 15, 8] and full["frames"] == 30 and full["only"] is None
    ex.only_w.value = 2  # decode the coarsest series alone
    assert ex.shown["only"] == 2 and ex.shown["jrmse"] != full["jrmse"]
