"""The predictor's map (m3g_lite.predictor_map): traced from a real forward pass, it follows the configuration."""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import pytest  # noqa: E402

from m3g_lite import predictor_map  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CKPT = ROOT / "checkpoints" / "predictor_m3g.pt"
pytestmark = pytest.mark.skipif(not CKPT.exists(), reason="the shipped predictor checkpoint is not there")


@pytest.fixture(scope="module")
def batch():
    from m3g_lite.stage2 import predictor_data
    from m3g_lite.train import collate

    data = predictor_data(ROOT / "data_samples")
    return collate([data.train[i] for i in range(2)])


def test_every_block_of_the_shipped_model_is_traced_with_its_shapes(batch):
    from m3g_lite.stage2 import m3g_from_checkpoint

    model = m3g_from_checkpoint(CKPT)
    traced = predictor_map.trace(model, batch)
    paths = {t.path for t in traced}
    parts, body = ("face", "upper", "hands", "lower"), ("upper", "hands", "lower")
    want = {"predictor.fusion_face", "predictor.fusion_body", "predictor.face_in", "predictor.hint_in",
            "predictor.san", "predictor.body_in", "predictor.body_tcat"}
    want |= {f"predictor.part_proj.{p}" for p in body} | {f"predictor.branches.{p}.full_tcat" for p in body}
    want |= {f"predictor.branches.{p}.{m}" for p in parts for m in ("tcn", "view_tcat", "latent_head", "heads")}
    want |= {f"tokenizers.tokenizers.{p}" for p in parts}
    assert paths == want
    by = {t.path: t for t in traced}
    c = model.config.predictor
    T, B = batch["audio"].shape[1], batch["audio"].shape[0]
    assert by["predictor.hint_in"].inputs == f"{B}x{T}x320"  # 319 body channels + the "known" flag
    assert by["predictor.body_tcat"].output == f"{B}x{T}x{c.width}"
    coarse = T // 2 ** (c.granularities - 1)
    assert by["predictor.branches.hands.heads"].output == f"[{B}x{T}x{c.codebook_size} .. {B}x{coarse}x{c.codebook_size}]"
    assert by["tokenizers.tokenizers.lower"].output == f"[{B}x{T} .. {B}x{coarse}] tokens"
    assert {t.owner for t in traced} == {"TokenPredictor", "_PartBranch", "PartTokenizers"}
    assert [t.block.row for t in traced] == sorted(t.block.row for t in traced)  # in the order the data flows
    fig = predictor_map.draw(traced)
    assert sum(1 for p in fig.axes[0].patches) == len(traced)  # one box per block


def test_the_map_follows_an_ablated_configuration(batch):
    from m3g_lite.stage1 import tokenizers_from_checkpoint
    from m3g_lite.bundle import M3G
    from m3g_lite.predictor import PredictorConfig

    tok = tokenizers_from_checkpoint(ROOT / "checkpoints" / "tokenizer_mgvqvae.pt")
    model = M3G(tok, PredictorConfig(speakers=(1, 2, 3, 4), use_full_body=False, separate_body_latents=False,
                                     use_tcn_view=False))
    paths = {t.path for t in predictor_map.trace(model, batch)}
    assert "predictor.part_proj.shared" in paths and "predictor.part_proj.upper" not in paths
    assert not any(p.endswith(".full_tcat") or p.endswith(".tcn") for p in paths)
    assert model.training  # trace leaves the mode as it found it
