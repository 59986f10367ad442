"""Temporal convolution networks: the encoders and decoders of the MGVQ-VAE (paper, Eq. 2, 5, 6).

The encoder of granularity i, ``TCN_i``, turns T frames into T / 2^i embeddings (Eq. 2); its decoder is a
transposed TCN with "the same scale of reception field" (Eq. 5); Eq. 6 divides every convolution's output
by its kernel size, ``r = Conv(f, ks, s, p) / ks``. Channels-last at the boundary (B, T, D) like the rest
of m3g_lite, (B, D, T) inside for ``conv1d``.

- :class:`ScaledConv1d`, :class:`ScaledConvTranspose1d`: Eq. 6, switchable (``scaled``), with three
  starts (:data:`INITS`: "pytorch", the literal reading; "compensated", which starts each scaled conv as
  its unscaled twin; "compensated-step", which also scales its Adam step by ks). Notebook 04 measures what
  each does to the coarse series.
- :class:`ResBlock`, :class:`TCNEncoder` (B, T, C) -> (B, T / 2^i, D).
- :data:`DECODERS`: :class:`TransTCNDecoder` (Eq. 5, the mirror of the encoder) and :class:`TCNDecoder`
  (upsample + convs, the "w/o TransTCN" ablation of Table 3). A new decoder is a class and an entry here.
- :func:`receptive_field`: how many frames one token sees.

The paper gives no layer counts, widths or kernel sizes; m3g_lite's choices are commented where they are
made (stride-2 halvings, no normalisation layers: a norm would undo Eq. 6). The shipped tokenizers use
``scaled=False`` (the paper's "Unscaled" row). What the paper claims and what this course measures:

- the paper's reconstruction table (Table 4) has Eq. 6 winning in every part, e.g. upper body JRMSE
  2.972 against the unscaled 3.181 (x1e-2, p < 0.0001);
- here it loses (``scripts/experiments/recipe_seeds.py``, upper body alone, seeds 0-4, 1500 steps, no dropout): the
  compensated start's held-out JRMSE is about 40 % above the unscaled network's, and some of its coarse
  series carry nothing. The cause is Adam's step, not the function Eq. 6 computes: "compensated-step",
  which keeps Eq. 6's forward pass and start but scales each conv's step by ks, matches the unscaled
  network within seed noise (notebook 04, "Recipes over five seeds", prints the numbers).

Shapes: B batch, T frames, C input channels, H hidden channels, D latent channels, N tokens;
i = log2 of the granularity.
"""
from __future__ import annotations

import torch
from torch import nn

INITS = ("pytorch", "compensated", "compensated-step")  # how a scaled conv starts and steps (_DividedByKernel)

__all__ = ["INITS", "ScaledConv1d", "ScaledConvTranspose1d", "ResBlock", "TCNEncoder", "TransTCNDecoder",
           "TCNDecoder", "DECODERS", "receptive_field"]


class _DividedByKernel:
    """Eq. 6 as a mixin for a torch conv class: the output (bias included) divided by ks when ``scaled``.

    ``init`` (only read when ``scaled``): "pytorch" keeps PyTorch's default
    weights (the literal reading), "compensated" multiplies them by ks once, at
    construction, so the scaled conv starts as the unscaled one. All draw the
    same random numbers: a scaled, compensated model and its unscaled twin start
    from the same function. "compensated-step" also marks the weights with
    ``lr_scale = ks``, which :func:`m3g_lite.train.train` reads: their Adam step
    is ks times larger, so the effective weight ``w / ks`` moves as the unscaled
    conv's would. Under Adam that makes Eq. 6 a pure re-parametrisation (the
    forward pass still divides by ks), exactly so without gradient clipping; the
    training loop's global-norm clip sees gradients ks times smaller, so there
    the two differ a little. Notebook 04 uses it to test why the compensated
    start trains worse.
    """

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int, stride: int = 1,
                 padding: int = 0, scaled: bool = True, init: str = "pytorch"):
        super().__init__(in_channels, out_channels, kernel_size, stride=stride, padding=padding)
        if init not in INITS:
            raise ValueError(f"{type(self).__name__}: init must be one of {INITS}, got {init!r}")
        self.scaled, self.init = scaled, init
        if scaled and init in ("compensated", "compensated-step"):
            # The paper leaves the initialisation open. "compensated": start the weights ks times
            # PyTorch's, so Conv/ks starts as the unscaled conv; Eq. 6 then changes only the step.
            with torch.no_grad():
                self.weight.mul_(kernel_size)
                if self.bias is not None:
                    self.bias.mul_(kernel_size)
        if scaled and init == "compensated-step":
            # Adam's step is about lr whatever the gradient's size, so a weight ks times larger moves ks times
            # less relative to itself: lr x ks undoes that (m3g_lite's test of the mechanism, not the paper's).
            for p in self.parameters(recurse=False):
                p.lr_scale = float(kernel_size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = super().forward(x)
        # Eq. 6 divides the whole conv output, bias included, by ks.
        return y / self.kernel_size[0] if self.scaled else y

    def extra_repr(self) -> str:
        return super().extra_repr() + f", scaled={self.scaled}" + (f", init={self.init}" if self.scaled and self.init != "pytorch" else "")


class ScaledConv1d(_DividedByKernel, nn.Conv1d):
    """A ``nn.Conv1d`` whose output (bias included) is divided by its kernel size (Eq. 6).

    ``scaled=False`` makes it a plain ``nn.Conv1d`` (the "Unscaled" ablation).
    Input and output (B, C, T), as ``nn.Conv1d``: the TCNs below transpose once
    at their boundary.
    """


class ScaledConvTranspose1d(_DividedByKernel, nn.ConvTranspose1d):
    """A ``nn.ConvTranspose1d`` divided by its kernel size, the TransTCN form of Eq. 6.

    The paper writes Eq. 6 for "each convolution operation in TCNs"; m3g_lite
    applies it to the transposed convolutions of the decoders too (one switch for
    the whole model), with ks the kernel size as written, although each output
    frame of a stride-s transposed conv sums only ks / s of the taps.
    """


class ResBlock(nn.Module):
    """``x + Conv1x1(ReLU(Conv_k(ReLU(x))))``, length-preserving; (B, H, T) -> (B, H, T).

    The kernel-3 conv mixes neighbouring time steps (at whatever rate the block
    runs: frames, or tokens of 2^i frames), the 1x1 conv mixes channels. No
    dilation: the stride-2 stages already widen the receptive field.
    """

    def __init__(self, channels: int, kernel_size: int = 3, scaled: bool = True, init: str = "pytorch"):
        super().__init__()
        self.conv = ScaledConv1d(channels, channels, kernel_size, padding=kernel_size // 2, scaled=scaled, init=init)
        self.mix = ScaledConv1d(channels, channels, 1, scaled=scaled, init=init)
        self.act = nn.ReLU()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.mix(self.act(self.conv(self.act(x))))


class TCNEncoder(nn.Module):
    """``TCN_i`` of Eq. 2: (B, T, C) -> (B, T / 2^i, D), one embedding per 2^i frames.

    Layers: ``proj`` (kernel 3, C -> H), ``down`` (i stride-2 stages: ReLU, conv
    kernel 4 stride 2 padding 1), ``res`` (``n_res`` residual blocks at the token
    rate), ReLU, ``out`` (kernel 3, H -> D). T must be a multiple of 2^i (the
    tokenizer pads to that). Receptive field: :func:`receptive_field`.
    """

    def __init__(self, in_dim: int, hidden: int, out_dim: int, downsample_log2: int = 0,
                 scaled: bool = True, n_res: int = 2, init: str = "pytorch"):
        super().__init__()
        self.downsample_log2 = downsample_log2
        self.proj = ScaledConv1d(in_dim, hidden, 3, padding=1, scaled=scaled, init=init)
        # Each stage halves the rate: a k4 s2 p1 conv maps 2n frames to n exactly, and
        # output n is centred on input frames 2n, 2n+1 (the ones that token stands for).
        self.down = nn.ModuleList(
            nn.Sequential(nn.ReLU(), ScaledConv1d(hidden, hidden, 4, stride=2, padding=1, scaled=scaled, init=init))
            for _ in range(downsample_log2))
        self.res = nn.Sequential(*[ResBlock(hidden, 3, scaled, init) for _ in range(n_res)])
        self.act = nn.ReLU()
        self.out = ScaledConv1d(hidden, out_dim, 3, padding=1, scaled=scaled, init=init)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        stride = 2 ** self.downsample_log2
        if x.shape[1] % stride:
            raise ValueError(f"TCNEncoder(downsample_log2={self.downsample_log2}): T={x.shape[1]} "
                             f"is not a multiple of {stride}; pad the sequence first")
        h = self.proj(x.transpose(1, 2))  # (B, C, T) -> (B, H, T)
        for stage in self.down:
            h = stage(h)  # (B, H, T') -> (B, H, T'/2)
        h = self.res(h)  # (B, H, T/2^i)
        return self.out(self.act(h)).transpose(1, 2)  # (B, D, T/2^i) -> (B, T/2^i, D)


class _Decoder(nn.Module):
    """The layers both decoders share: ``proj`` (kernel 3, D -> H), ``res``, ``up`` (i stages, made by
    :meth:`_up_stage`), ReLU, ``out`` (kernel 3, H -> C). (B, N, D) -> (B, N * 2^i, C)."""

    def __init__(self, in_dim: int, hidden: int, out_dim: int, upsample_log2: int = 0,
                 scaled: bool = True, n_res: int = 2, init: str = "pytorch"):
        super().__init__()
        self.upsample_log2 = upsample_log2
        self.proj = ScaledConv1d(in_dim, hidden, 3, padding=1, scaled=scaled, init=init)
        self.res = nn.Sequential(*[ResBlock(hidden, 3, scaled, init) for _ in range(n_res)])
        self.up = nn.ModuleList(self._up_stage(hidden, scaled, init) for _ in range(upsample_log2))
        self.act = nn.ReLU()
        self.out = ScaledConv1d(hidden, out_dim, 3, padding=1, scaled=scaled, init=init)

    @staticmethod
    def _up_stage(hidden: int, scaled: bool, init: str) -> nn.Module:
        raise NotImplementedError

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        h = self.res(self.proj(z.transpose(1, 2)))  # (B, D, N) -> (B, H, N)
        for stage in self.up:
            h = stage(h)  # (B, H, n) -> (B, H, 2n)
        return self.out(self.act(h)).transpose(1, 2)  # (B, C, N 2^i) -> (B, N 2^i, C)


class TransTCNDecoder(_Decoder):
    """``TransTCN_i`` of Eq. 5: (B, N, D) -> (B, N * 2^i, C), the mirror of :class:`TCNEncoder`.

    Layers in the encoder's reverse order: ``proj`` (kernel 3, D -> H), ``res``,
    ``up`` (i stages: ReLU, transposed conv kernel 4 stride 2 padding 1, which
    maps n steps to exactly 2n), ReLU, ``out`` (kernel 3, H -> C). Being the
    transpose of the encoder's layer pattern, one token reaches exactly as many
    output frames as the encoder's token saw input frames: the "same scale of
    reception field" of Eq. 5 (checked in tests/test_tokenizer.py).
    """

    @staticmethod
    def _up_stage(hidden: int, scaled: bool, init: str) -> nn.Module:
        return nn.Sequential(nn.ReLU(), ScaledConvTranspose1d(hidden, hidden, 4, stride=2, padding=1, scaled=scaled,
                                                              init=init))


class TCNDecoder(_Decoder):
    """The decoder of earlier VQ-VAEs (EMAGE, T2M-GPT): upsample, then ordinary convs.

    (B, N, D) -> (B, N * 2^i, C). Same layers as :class:`TransTCNDecoder` except
    each ``up`` stage: nearest-neighbour upsampling x2, conv kernel 3, ReLU. A
    token is first copied onto its 2^i frames, then smoothed by small kernels,
    instead of being spread by a learned transposed kernel. This is the
    "w/o TransTCN" ablation (paper, Table 3). With i = 0 there is nothing to
    upsample and the two decoders are the same network.

    What differs from TransTCN is not the reach (one token reaches the same
    frames: copy-then-kernel-3 touches the same 4 positions as a kernel-4
    stride-2 transposed conv) but the freedom: per channel pair, the two frames
    a token is copied onto share 3 taps (even frame ``w0 z[m-1] + (w1+w2) z[m]``,
    odd frame ``(w0+w1) z[m] + w2 z[m+1]``), where the transposed conv has 4
    independent taps. The TCN decoder is a constrained TransTCN.
    """

    @staticmethod
    def _up_stage(hidden: int, scaled: bool, init: str) -> nn.Module:
        # Nearest (not linear) upsampling, as in T2M-GPT's and EMAGE's decoders.
        return nn.Sequential(nn.Upsample(scale_factor=2, mode="nearest"),
                             ScaledConv1d(hidden, hidden, 3, padding=1, scaled=scaled, init=init), nn.ReLU())


# TokenizerConfig.decoder -> the decoder class (one per series, built with the same arguments)
DECODERS: dict[str, type[_Decoder]] = {"transtcn": TransTCNDecoder, "tcn": TCNDecoder}


def receptive_field(downsample_log2: int, n_res: int = 2) -> int:
    """Frames one token of :class:`TCNEncoder` sees: ``(2 n_res + 5) * 2^i``.

    Walking back from one output step at stride S = 2^i: ``out`` (kernel 3) adds
    2S frames, each residual block 2S, the halvings 3 (S/2 + ... + 1) = 3(S - 1),
    ``proj`` 2: 1 + 2S + 2 n_res S + 3S - 3 + 2. The TransTCN decoder's token
    reaches the same number of output frames.
    """
    s = 2 ** downsample_log2
    return (2 * n_res + 5) * s
