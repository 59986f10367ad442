"""The feature network behind FGD: a motion auto-encoder of m3g_lite's own, and its statistics.

FGD (Frechet Gesture Distance, Yoon et al. 2020) compares the distributions of
real and generated motion in the feature space of an auto-encoder trained on
real motion. Its value depends entirely on that network: an FGD is comparable
only with another FGD computed by the *same* network. EMAGE (Liu et al.,
CVPR 2024) ships a skeleton-convolution auto-encoder trained on BEAT2 (330-d
Rot6D in, stride 2 per layer, 240-d features); its weights are BEAT2-derived
and are not redistributed here. This module is the course's stand-in, trained on
``data_samples`` by ``scripts/recipes/train_feature_net.sh``:

    x (B, T, 330) Rot6D of all 55 joints
      -> conv k3 -> 3 x [LeakyReLU, conv k4 s2]  -> conv k3 -> z (B, T/8, F)   encoder: one feature per 8 frames
      -> the mirror with transposed convs       -> x^ (B, T, 330)            decoder (training only)

trained with an L1 reconstruction loss plus an L1 velocity loss. Choices (the
reference does not bind us): F = 64 features (EMAGE 240; our held-out split has
about 300 feature vectors, and a covariance needs many more samples than
dimensions), one feature per 8 frames, sequences cropped to a multiple of 32
frames as EMAGE's evaluator does.

The checkpoint also carries the **mean speed of every joint** over the
training motion, which beat consistency normalises by
(:func:`m3g_lite.metrics.beat_consistency`).

Shapes: B batch, T frames, F feature width, J joints.
"""
from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from .motion import FEATURE_SLICES, Motion
from .paths import CHECKPOINTS
from .losses import LossOutput

__all__ = ["FeatureNetConfig", "MotionAutoencoder", "CROP", "DEFAULT_PATH", "shipped_feature_net", "bc_joints",
           "train_feature_net", "held_out_l1"]

CROP = 32  # sequences are cropped to a multiple of 32 frames before encoding (as EMAGE's evaluator)
DEFAULT_PATH = CHECKPOINTS / "feature_net.pt"


@dataclasses.dataclass(frozen=True)
class FeatureNetConfig:
    in_dim: int = 330        # 55 joints x Rot6D
    hidden: int = 128
    feature_dim: int = 64    # F (EMAGE: 240; see the module docstring)
    n_down: int = 3          # stride-2 stages: one feature per 2^3 = 8 frames
    w_vel: float = 1.0       # weight of the L1 velocity term


def bc_joints(motion: Motion) -> np.ndarray:
    """(T, 55, 3) joint positions as beat consistency wants them: root orientation, translation
    and jaw zeroed (EMAGE's evaluation code, PantoMatrix), so only the body's own movement counts."""
    poses = motion.poses.copy()
    poses[:, 0] = 0.0    # global orientation
    poses[:, 22] = 0.0   # jaw
    m = dataclasses.replace(motion, poses=poses, trans=np.zeros_like(motion.trans))
    return m.joints()


class MotionAutoencoder(nn.Module):
    def __init__(self, config: FeatureNetConfig = FeatureNetConfig()):
        super().__init__()
        self.config = c = config
        act = nn.LeakyReLU(0.2)
        enc = [nn.Conv1d(c.in_dim, c.hidden, 3, padding=1)]
        for _ in range(c.n_down):
            enc += [act, nn.Conv1d(c.hidden, c.hidden, 4, stride=2, padding=1)]
        enc += [act, nn.Conv1d(c.hidden, c.feature_dim, 3, padding=1)]
        self.encoder = nn.Sequential(*enc)
        dec = [nn.Conv1d(c.feature_dim, c.hidden, 3, padding=1)]
        for _ in range(c.n_down):
            dec += [act, nn.ConvTranspose1d(c.hidden, c.hidden, 4, stride=2, padding=1)]
        dec += [act, nn.Conv1d(c.hidden, c.in_dim, 3, padding=1)]
        self.decoder = nn.Sequential(*dec)
        # evaluation statistics, set by fit_stats from the training motion
        self.register_buffer("joint_speed_mean", torch.ones(55))  # (J,) m/s, for beat consistency

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """(B, T, 330) with T a multiple of 2^n_down -> (B, T / 2^n_down, F)."""
        return self.encoder(x.transpose(1, 2)).transpose(1, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.encode(x).transpose(1, 2)).transpose(1, 2)

    def loss(self, batch) -> LossOutput:
        x = batch["features"][..., FEATURE_SLICES["rot6d"]]  # (B, T, 330) Rot6D of the 55 joints
        y = self(x)
        rec = F.l1_loss(y, x)
        vel = F.l1_loss(y[:, 1:] - y[:, :-1], x[:, 1:] - x[:, :-1])
        return LossOutput(rec + self.config.w_vel * vel, {"rec": rec.detach(), "vel": vel.detach()})

    @torch.no_grad()
    def fit_stats(self, motions: list[Motion]) -> "MotionAutoencoder":
        speeds = [np.linalg.norm(np.diff(bc_joints(m), axis=0), axis=-1) * m.fps for m in motions]  # (T-1, J) each
        self.joint_speed_mean.copy_(torch.from_numpy(np.concatenate(speeds).mean(0)))
        return self

    @torch.no_grad()
    def features(self, motions: Motion | list[Motion]) -> np.ndarray:
        """Every clip cropped to a multiple of 32 frames and encoded: (sum T_k / 8, F) float64."""
        motions = [motions] if isinstance(motions, Motion) else list(motions)
        was = self.training
        self.eval()
        out = []
        for m in motions:
            T = len(m) // CROP * CROP
            if T == 0:
                raise ValueError(f"FGD features: a clip of {len(m)} frames is shorter than {CROP}")
            out.append(self.encode(_rot6d(m, T))[0].double().numpy())
        self.train(was)
        return np.concatenate(out)


def _rot6d(m: Motion, T: int) -> torch.Tensor:
    """(1, T, 330) float32: the Rot6D features of the clip's first T frames, what the network reads."""
    return torch.from_numpy(m.to_features()[:T, FEATURE_SLICES["rot6d"]]).float()[None]


def train_feature_net(data, cfg, checkpoint=None):
    """FGD's feature network trained on the training windows of ``data`` (:func:`m3g_lite.stage1.tokenizer_data`):
    the recipe of ``python -m m3g_lite train-feature-net``. ``cfg``: a :class:`m3g_lite.train.TrainConfig`.
    Returns (the network, the :class:`m3g_lite.train.TrainResult`)."""
    from .train import train

    torch.manual_seed(cfg.seed)
    net = MotionAutoencoder().fit_stats([c.motion for c in data.train.clips])
    return net, train(net, data.train, None, cfg, checkpoint=checkpoint, progress=False)


@torch.no_grad()
def held_out_l1(net: MotionAutoencoder, motions: list[Motion]) -> float:
    """Mean over clips of the network's L1 reconstruction error of each clip's Rot6D (Rot6D units), every clip
    cropped to a multiple of CROP frames."""
    errs = []
    for m in motions:
        x = _rot6d(m, len(m) // CROP * CROP)
        errs.append(float(F.l1_loss(net(x), x)))
    return float(np.mean(errs))


@functools.cache
def _load(path: str) -> MotionAutoencoder:
    from .checkpoint import load_checkpoint

    net = MotionAutoencoder()
    load_checkpoint(path, net)
    return net.eval()


def shipped_feature_net(path: str | Path = DEFAULT_PATH) -> MotionAutoencoder:
    """The course's FGD network (loaded once per process)."""
    return _load(str(Path(path).resolve()))
