"""Inference-only CPU path of the EnlightenGAN generator: oneDNN convolutions in channels-last layout.

Same arithmetic as :class:`enhancers.enlightengan.model.EnlightenGANGenerator` up to float32
summation order (max |Δ| ~1e-5 on outputs of magnitude ~3, the same spread as 1 vs 2 threads of the
plain module):

* activations stay channels-last (NHWC) end to end, so oneDNN never reorders between layers;
* each conv runs as ``mkldnn._convolution_pointwise`` with its LeakyReLU fused as a post-op;
* the concatenation [deconvN(up), skip · A] before conv6_1 … conv9_1 is never built: the conv is
  split by input channels and the second half adds onto the first through oneDNN's binary ``add``
  post-op (oneDNN takes no LeakyReLU after a binary post-op, so it runs in place after);
* BatchNorm folded into the next conv where that is exact (12 of the 17, :data:`FOLDED`), else run
  with the module's own parameters.

The fold. BN comes after the LeakyReLU, so it cannot go into its own conv; it goes into the next one:
BN(y) = s·y + t, and conv(BN(y)) = conv'(y) with W' = W·s (per input channel) and
b' = b + Σ_taps W·t. That is exact inside the image, not at its border: conv pads BN(y) with zeros,
i.e. y with −t/s, while conv' pads y with zeros, so at a border pixel conv' counts W·t for the taps
that fall outside. Those taps depend only on the border type (edge or corner), so the missing
amount K_type − Σ_taps W·t is a per-channel constant per type, precomputed in float64 (K_type =
conv of a constant t map with zero padding, at that type's position). After the conv, the border
rows and columns get it added back — before the activation: the fused LeakyReLU is inverted there
(y < 0: v = y / 0.2, within 1 ulp) and re-applied. The fold applies where the BN output reaches a
conv directly or through the bilinear ×2 upsampling (whose weights sum to 1, so up(s·y + t) =
s·up(y) + t); not for c1…c4 (they are max-pooled, which commutes with s only for s > 0, and
multiplied by A, which makes t·A not a per-channel constant) nor bn5_1 (multiplied by A5).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from enhancers.enlightengan.model import LEAK, MACS_PER_PIXEL, finish, prepare, upsample

_ONE, _PAD = [1, 1], [1, 1]
#: BN → the conv it is folded into (through the ×2 upsampling for the deconvs)
FOLDED = {"bn1_1": "conv1_2", "bn2_1": "conv2_2", "bn3_1": "conv3_2", "bn4_1": "conv4_2", "bn6_1": "conv6_2",
          "bn7_1": "conv7_2", "bn8_1": "conv8_2", "bn9_1": "conv9_2", "bn5_2": "deconv5", "bn6_2": "deconv6",
          "bn7_2": "deconv7", "bn8_2": "deconv8"}


def onednn_available() -> bool:
    try:
        return torch.backends.mkldnn.is_available() and hasattr(torch.ops.mkldnn, "_convolution_pointwise")
    except Exception:
        return False


class FastGenerator(nn.Module):
    """A copy of a loaded generator's weights laid out for oneDNN; ``forward(x, A) -> (output, latent)``."""

    macs_per_pixel = MACS_PER_PIXEL
    full_macs_per_pixel = MACS_PER_PIXEL  # nothing is pruned: the random and released nets have no dead filters

    def __init__(self, model: nn.Module, fold: bool = True):
        super().__init__()
        self.align_corners = model.align_corners
        self.oneDNN = onednn_available()
        cl = torch.channels_last
        self.w, self.b, self.bn = {}, {}, {}
        for name, module in model.named_children():
            if isinstance(module, nn.Conv2d):
                w = module.weight.detach().float()
                if name in ("conv6_1", "conv7_1", "conv8_1", "conv9_1"):
                    half = w.shape[1] // 2  # [upsampled branch, skip] halves of the concatenation
                    self.w[name] = [w[:, :half].contiguous(memory_format=cl), w[:, half:].contiguous(memory_format=cl)]
                else:
                    self.w[name] = [w.contiguous(memory_format=cl)]
                self.b[name] = module.bias.detach().float().contiguous()
            elif isinstance(module, nn.BatchNorm2d):
                self.bn[name] = (module.running_mean.detach().float(), module.running_var.detach().float(),
                                 module.weight.detach().float(), module.bias.detach().float(), module.eps)
        # folded copies: conv name -> (W', b', border constants K_type − Σ W·t as O×3×3, the BN's name)
        self.folded: dict = {}
        for bn_name, conv_name in (FOLDED.items() if fold else ()):
            mean, var, gamma, beta, eps = (v.double() if torch.is_tensor(v) else v for v in self.bn[bn_name])
            scale = gamma / torch.sqrt(var + eps)
            shift = beta - mean * scale
            w = getattr(model, conv_name).weight.detach().double()
            b = getattr(model, conv_name).bias.detach().double()
            taps = (w * shift[None, :, None, None]).sum(1)  # O×3×3: Σ_c W·t per tap
            inside = F.conv2d(shift[None, :, None, None].expand(1, -1, 3, 3), w, padding=1)[0]  # K_type
            self.folded[conv_name] = ((w * scale[None, :, None, None]).float().contiguous(memory_format=cl),
                                      (b + taps.sum((1, 2))).float(),
                                      (inside - taps.sum((1, 2))[:, None, None]).float(), bn_name)

    def conv(self, name: str, *inputs: torch.Tensor, act: bool = True) -> torch.Tensor:
        weights, bias = self.w[name], self.b[name]
        k = weights[0].shape[-1]
        pad = _PAD if k == 3 else [0, 0]
        if len(inputs) == 1:
            return torch.ops.mkldnn._convolution_pointwise(inputs[0], weights[0], bias, pad, _ONE, _ONE, 1,
                                                           "leaky_relu" if act else "none",
                                                           [LEAK] if act else [], "")
        y = torch.ops.mkldnn._convolution_pointwise(inputs[0], weights[0], bias, pad, _ONE, _ONE, 1,
                                                    "none", [], "")
        y = torch.ops.mkldnn._convolution_pointwise.binary(inputs[1], y, weights[1], None, pad, _ONE, _ONE, 1,
                                                           "add", None, None, [], "")
        return F.leaky_relu_(y, LEAK) if act else y

    def batch_norm(self, name: str, t: torch.Tensor) -> torch.Tensor:
        mean, var, weight, bias, eps = self.bn[name]
        return F.batch_norm(t, mean, var, weight, bias, False, 0.0, eps)

    def block(self, name: str, *inputs: torch.Tensor) -> torch.Tensor:
        """conv → LeakyReLU → BN, the BN left to the next conv when it is folded there."""
        y = self.consume(f"conv{name}", *inputs)
        return y if FOLDED.get(f"bn{name}") in self.folded else self.batch_norm(f"bn{name}", y)

    def consume(self, name: str, *inputs: torch.Tensor, act: bool = True) -> torch.Tensor:
        """Conv ``name`` on its inputs, which are pre-BN when that BN is folded into it."""
        if name not in self.folded:
            return self.conv(name, *inputs, act=act)
        weight, bias, border, bn_name = self.folded[name]
        (t,) = inputs
        height, width = t.shape[2:]
        if height < 3 or width < 3:  # no interior: unfold (the constants are for >= 3×3 maps)
            return self.conv(name, self.batch_norm(bn_name, t), act=act)
        y = torch.ops.mkldnn._convolution_pointwise(t, weight, bias, _PAD, _ONE, _ONE, 1,
                                                    "leaky_relu" if act else "none", [LEAK] if act else [], "")
        # the taps outside the image: add back what the zero padding of BN(y) would have given
        for rows, i in ((slice(0, 1), 0), (slice(height - 1, height), 2)):
            for cols, j in ((slice(0, 1), 0), (slice(1, width - 1), 1), (slice(width - 1, width), 2)):
                self._fix(y, rows, cols, border[:, i, j], act)
        for cols, j in ((slice(0, 1), 0), (slice(width - 1, width), 2)):
            self._fix(y, slice(1, height - 1), cols, border[:, 1, j], act)
        return y

    @staticmethod
    def _fix(y: torch.Tensor, rows: slice, cols: slice, delta: torch.Tensor, act: bool) -> None:
        part = y[:, :, rows, cols]
        if act:  # undo the fused LeakyReLU, correct, redo it
            part = torch.where(part < 0, part / LEAK, part)
        part = part + delta[None, :, None, None]
        y[:, :, rows, cols] = F.leaky_relu(part, LEAK) if act else part

    @torch.inference_mode()
    def forward(self, x: torch.Tensor, attention: torch.Tensor, debug: dict | None = None):
        """As the plain module's forward; ``debug`` receives only ``r`` (conv10's output, cropped)."""
        if not self.oneDNN or x.device.type != "cpu" or x.dtype != torch.float32:
            raise RuntimeError("FastGenerator runs on CPU float32 with oneDNN")
        x, (a1, a2, a3, a4, a5), (top, bottom, left, right), halved = prepare(x, attention)
        cl = torch.channels_last
        # 1-channel maps: NCHW and NHWC are the same bytes, so these broadcast over NHWC features
        a1, a2, a3, a4, a5 = (a.contiguous(memory_format=cl) for a in (a1, a2, a3, a4, a5))

        c1 = self.block("1_2", self.block("1_1", torch.cat([x, a1], 1).contiguous(memory_format=cl)))
        c2 = self.block("2_2", self.block("2_1", F.max_pool2d(c1, 2)))
        c3 = self.block("3_2", self.block("3_1", F.max_pool2d(c2, 2)))
        c4 = self.block("4_2", self.block("4_1", F.max_pool2d(c3, 2)))
        c5 = self.block("5_2", self.block("5_1", F.max_pool2d(c4, 2)).mul_(a5))

        ac = self.align_corners
        c6 = self.block("6_2", self.block("6_1", self.consume("deconv5", upsample(c5, ac), act=False), c4 * a4))
        c7 = self.block("7_2", self.block("7_1", self.consume("deconv6", upsample(c6, ac), act=False), c3 * a3))
        c8 = self.block("8_2", self.block("8_1", self.consume("deconv7", upsample(c7, ac), act=False), c2 * a2))
        c9 = self.consume("conv9_2", self.block("9_1", self.consume("deconv8", upsample(c8, ac), act=False), c1 * a1))
        r = self.conv("conv10", c9, act=False).contiguous()
        latent = r * a1
        output = latent + x
        return finish(output, latent, (top, bottom, left, right), halved, ac, r, debug)

