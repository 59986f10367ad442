"""Does the face branch hear the speech? The measurements behind notebook 06's section 5a (issue 30).

The corpus drives the mouth from the speech (expression 0 is the amplitude times how open the phone is), so
the face is the one stream the speech determines. :func:`face_path` follows the speech along the face's path
through a trained :class:`m3g_lite.bundle.M3G`, on windows of a :class:`m3g_lite.data.Windows`:

- ``alpha_face``, ``alpha_body``: Eq. 8's mean weight of the audio features in the fused features (1 - alpha
  weighs the words), for the face stream and the body stream;
- ``probe_r2``: R^2 of a ridge probe from the face's fused features (Eq. 8's output, d channels per frame) to
  expression 0, fitted on the ``train`` windows and scored on the ``held`` windows. ``probe_r2_audio`` is the
  same probe from the raw audio columns the predictor reads (its ``audio_dim``), the same frame only: what the
  fusion's features add to the audio itself;
- ``grad_ce``, ``grad_mse``: the norm of the gradient that the face's classification term (w_cls x mean CE
  over series, Eq. 17) and its latent term (w_latent x MSE, Eq. 14) each send to the face's fusion module
  (its audio encoder and Eq. 8's MLP), on one batch of held-out windows: which loss term teaches the face
  to listen.

Shapes: B windows, T frames, d fusion width.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F

from ..motion import FEATURE_SLICES

__all__ = ["FacePath", "face_path", "probe_r2"]

EXPR0 = FEATURE_SLICES["expressions"].start  # expression 0's column in the 437 features


class FacePath(NamedTuple):
    alpha_face: float
    alpha_body: float
    probe_r2: float
    probe_r2_audio: float
    grad_ce: float
    grad_mse: float


def probe_r2(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, y_test: np.ndarray,
             ridge: float = 1e-2) -> float:
    """R^2 on (x_test, y_test) of a ridge regression (with intercept, inputs standardised on the training set)
    fitted on (x_train, y_train). x: (N, C), y: (N,)."""
    mu, sd = x_train.mean(0), x_train.std(0) + 1e-8
    a = np.c_[(x_train - mu) / sd, np.ones(len(x_train))]
    pen = ridge * len(a) * np.eye(a.shape[1])
    pen[-1, -1] = 0.0  # the intercept is not penalised (as m3g_lite.ridge): y need not be centred
    w = np.linalg.solve(a.T @ a + pen, a.T @ y_train)
    pred = np.c_[(x_test - mu) / sd, np.ones(len(x_test))] @ w
    return float(1 - ((y_test - pred) ** 2).sum() / ((y_test - y_test.mean()) ** 2).sum())


def _batch(windows, n: int, seed: int):
    from ..train import collate

    idx = np.random.default_rng(seed).choice(len(windows), min(n, len(windows)), replace=False)
    return collate([windows[int(i)] for i in sorted(idx)])


def _fused(model, batch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(face fused features (B, T, d), face alpha, body alpha) of Eq. 8."""
    x = model.inputs(batch)
    face = model.predictor.fusion_face(x["audio"], x["words"])
    body = model.predictor.fusion_body(x["audio"], x["words"])
    return face.fused, face.alpha, body.alpha


def face_path(model, train, held, windows: int = 64, seed: int = 0) -> FacePath:
    """The measurements of the module docstring on ``windows`` random windows of ``train`` (the probe's fit)
    and of ``held`` (everything else), numpy seed ``seed``. The model is left in eval mode, its gradients
    cleared."""
    model.eval()
    tr, ho = _batch(train, windows, seed), _batch(held, windows, seed)
    with torch.no_grad():
        f_tr, _, _ = _fused(model, tr)
        f_ho, a_face, a_body = _fused(model, ho)
    y_tr = tr["features"][..., EXPR0].reshape(-1).numpy()
    y_ho = ho["features"][..., EXPR0].reshape(-1).numpy()
    r2 = probe_r2(f_tr.flatten(0, 1).numpy(), y_tr, f_ho.flatten(0, 1).numpy(), y_ho)
    cols = [model.audio_columns(b["audio"]).flatten(0, 1).numpy() for b in (tr, ho)]  # the columns the predictor reads
    r2_audio = probe_r2(cols[0], y_tr, cols[1], y_ho)

    c = model.config.predictor
    params = [p for p in model.predictor.fusion_face.parameters() if p.requires_grad]
    toks, codes = model.targets(ho["features"])
    out = model(ho)
    ce = torch.stack([F.cross_entropy(lg.flatten(0, 1), q.flatten()) for lg, q in zip(out.logits["face"], toks["face"])]).mean()
    mse = torch.stack([F.mse_loss(h, z) for h, z in zip(out.latents["face"], codes["face"])]).mean()
    norms = []
    for term in (c.w_cls * ce, c.w_latent * mse):
        grads = torch.autograd.grad(term, params, retain_graph=True, allow_unused=True)
        norms.append(float(torch.sqrt(sum((g ** 2).sum() for g in grads if g is not None))))
    model.zero_grad(set_to_none=True)
    return FacePath(float(a_face.mean()), float(a_body.mean()), r2, r2_audio, norms[0], norms[1])
