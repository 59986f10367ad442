"""Shared fixtures."""
import pytest
import torch


@pytest.fixture(scope="module")
def one_thread():
    """Tiny models run faster on one thread (no synchronisation), and do not crawl when the CPU is shared."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def tiny_m3g():
    """A factory of tiny, untrained M3G bundles (seeded, eval mode): ``tiny_m3g(**PredictorConfig overrides)``."""
    import numpy as np

    from m3g_lite.bundle import M3G
    from m3g_lite.predictor import PredictorConfig
    from m3g_lite.part_tokenizers import PartTokenizers, part_config

    def make(**overrides):
        torch.manual_seed(0)
        tok = PartTokenizers(lambda p: part_config(p, hidden=8, latent_dim=8, codebook_size=16))
        cfg = PredictorConfig(**{"width": 16, "heads": 2, "ff": 32, "tcn_hidden": 8, "speakers": (1, 2), **overrides})
        return M3G(tok, cfg, word_table=np.random.default_rng(0).normal(size=(6046, 50))).eval()
    return make
