"""The face's read-out, per channel: where the speech says something, and where it says nothing.

Generation reads the face out of its predicted token distributions as expected codes
(:data:`m3g_lite.generate.FACE_READOUT`). One face token codes all 106 model-side channels at once: the
mouth, which the speech determines, and the brows, blinks and slow idle variation, which it does not
(:mod:`m3g_lite.corpus.face`). :func:`m3g_lite.metrics.channel_errors` measures the face MSE channel by channel (notebook
06, section 5a): the expected code cuts the mouth's error to a sixth of the statue's, but on the channels
the speech does not determine it is slightly *worse* than the statue, because the code that carries the
mouth also carries some brow and blink that belong to other training windows.

The fix (m3g_lite's, the paper does not say how the face is read out): a per-channel gain that shrinks
each channel of the read-out towards the training clips' mean face, by as much as the prediction fails
to follow that channel there, ``y' = c + g * (y - c)`` with ``g = clip(<y - c, t - c> / <y - c, y - c>,
0, 1)``: the least-squares gain of the prediction ``y`` against the truth ``t`` per channel, over every
frame of the training windows (:func:`fit_face_readout`; the model has seen them, so its gains are if
anything too high: a conservative shrink). Clipped to [0, 1]: it may only pull a channel towards the
mean, never amplify it. It changes no token, so the body, the tokens' accuracies and every body column
are unchanged; the gains live in the M3G bundle (``face_center``, ``face_gain``) and so in its checkpoint,
and a checkpoint from before them loads with the identity (``g = 1``).

Shapes: T frames, C the face tokenizer's model-side channels.
"""
from __future__ import annotations

import torch

__all__ = ["fit_face_readout", "without_gains"]

@torch.no_grad()
def fit_face_readout(model, windows, batch_size: int = 64) -> dict:
    """Fit ``model``'s per-channel face gains on ``windows`` (its training windows: items of a
    :class:`m3g_lite.data.Windows` with "features", "audio", "words", "speaker") and set them in the model.

    The face's scores depend on the speech, the words and the speaker only (not on the seed motion:
    :class:`m3g_lite.predictor.TokenPredictor`), so one forward pass per window gives the expected codes
    generation decodes there. The gains are reset to the identity first; they are then the clipped
    least-squares slopes of the module docstring, around the windows' mean model-side face. Returns
    {"gain": (C,) list, "center": (C,) list, "frames": frames used}.
    """
    from .train import collate

    if "face" not in model.tokenizers.parts:
        raise ValueError("fit_face_readout: the model has no face tokenizer")
    if len(windows) == 0:
        raise ValueError("fit_face_readout: no windows to fit on")
    was_training = model.training
    model.eval()  # no dropout in the read-out being fitted
    model.face_center.zero_()
    model.face_gain.fill_(1.0)  # the read-out being fitted is the plain expected code
    face = model.tokenizers["face"]
    pred, true = [], []
    for a in range(0, len(windows), batch_size):
        batch = collate([windows[i] for i in range(a, min(len(windows), a + batch_size))])
        logits = model(batch, latents=False).logits["face"]  # G x (B, N_i, K)
        pred.append(face.decode_expected([lg.softmax(dim=-1) for lg in logits]).reshape(-1, face.config.in_dim))
        true.append(model.tokenizers.to_model("face", batch["features"].float()).reshape(-1, face.config.in_dim))
    y, t = torch.cat(pred).double(), torch.cat(true).double()  # (B T, C)
    center = t.mean(0)
    a, b = y - center, t - center
    den = (a * a).sum(0)
    # a channel the prediction holds constant: its gain does not matter, and 1 leaves it as it is
    gain = torch.where(den > 1e-12, (a * b).sum(0) / den.clamp_min(1e-12), torch.ones_like(den)).clamp(0.0, 1.0)
    model.face_center.copy_(center.to(model.face_center.dtype))
    model.face_gain.copy_(gain.to(model.face_gain.dtype))
    model.train(was_training)
    return {"gain": gain.tolist(), "center": center.tolist(), "frames": int(len(t))}


def without_gains(model):
    """A copy of ``model`` whose face read-out is the plain expected code (gains 1): what the gains change."""
    import copy

    plain = copy.deepcopy(model)
    plain.face_center.zero_()
    plain.face_gain.fill_(1.0)
    return plain
