"""SCT (Ye et al., IEEE RA-L 2022), the spatial-channel Transformer enhancer, in its tracking placement.

Registered as ``sct``. The network is :mod:`enhancers.sct.model` (bit-faithful to vision4robotics/SCT's
``SCT_model.py``), its CPU inference path :mod:`enhancers.sct.fast`. Weights: the authors'
``model_latest.pth`` (a bare state dict of 108 tensors), loaded weights-only and strictly; its tag
``sct.authors`` (the default) is ``enhancers/sct/weights/model_latest.pth``, where a user puts the
file (it is not bundled).

The placement is LDEnhancer's SOT_test, as the golden has it (``../shared/reference/sct/README.md``
4 b1): the crop in **BGR** order / 255, the network in eval mode, the output clamped to [0, 1]. Every
input is resized to 112² (and padded to 128²) inside the network and its six maps resized back, so
the cost is the same for a 127² patch and a 1280×720 frame; there is no ``map_size``.

Parameters that reproduce the authors' other placement (their own trackers, README 4 b2):

* ``train_mode`` (default False): the network left in training mode, as the authors' HiFT, SiamAPN++,
  SiamRPN++ and DiMP test scripts leave it (they never call ``.eval()``): the four BatchNorms
  normalise with each call's batch statistics and encoderlayer_1's DropPath(0.1) drops each of its two
  branches with probability 0.1 per call, so outputs vary from call to call. Runs the faithful module.
* ``seed`` (train mode only): the DropPath draws come from a private ``torch.Generator`` seeded with
  it, so ``SCT(train_mode=True, seed=s)``'s first call is the authors' call after
  ``torch.manual_seed(s)``; None draws from torch's global generator, as the authors' code does.
* ``channel_order``: ``"bgr"`` (default; SOT_test and the pysot-family trackers feed BGR crops) or
  ``"rgb"`` (the authors' pytracking DiMP wrapper and their image script feed RGB). The order changes
  the output: the network is not symmetric in its channels.
"""

from __future__ import annotations

from typing import Optional

import numba
import numpy as np
import torch

from enhancers.base import Enhancer, require_weights
from enhancers.learned import bilinear_taps, torch_lerp
from enhancers.sct.fast import FastSCT, onednn_available
from enhancers.sct.model import CORE, CURVE_STEPS, MACS, PAD, SCTNet, curve, maps_out, relative_position_index
from toolkit.core.errors import ToolkitError
from toolkit.core.weights import load_weights

__all__ = ["SCT", "SCTNet"]

CHANNEL_ORDERS = ("bgr", "rgb")


def load_sct(model: SCTNet, path) -> int:
    """Load a ``model_latest.pth``-layout file strictly (weights-only) into ``model``; returns how many
    |w| < 1e-30 were flushed. The relative-position index buffers must be the Swin index of a 4×4
    window, as the authors' module computes them: another index would silently permute the biases."""
    try:
        flushed = load_weights(model, path)
    except ToolkitError as error:
        if error.message.startswith("weights do not fit"):  # name the file a user should have given
            raise ToolkitError(error.message.replace("weights do not fit SCTNet",
                                                     "not an SCT model_latest.pth (108 tensors)"), error.path) from None
        raise
    expected = relative_position_index()
    for name, buffer in model.named_buffers():
        if name.endswith("relative_position_index") and not torch.equal(buffer, expected):
            raise ToolkitError(f"not an SCT model_latest.pth: {name} is not the Swin index of a 4×4 window", path)
    return flushed


@numba.njit(cache=True, parallel=True, nogil=True)
def _upsampled_steps(bgr, maps, rows, cols, out, quantize):
    # The 6×h×w maps [r_b, r_g, r_r, n_b, n_g, n_r] resized bilinearly to the frame as torch's, the 8
    # steps x ← x + n; x ← x + r·(x² − x) on each value (x·x is torch.pow(x, 2)), clamped, ×255 rounded
    # when quantize. Each small row is resized along the columns once (the index gathers: h rows, not
    # H), laid out as the frame's interleaved B, G, R, so that each frame row is one contiguous,
    # vectorised sweep over its 3·W values: blend two wide rows, then the serial 8-step chain with the
    # row's values side by side (one pixel at a time, the chain's latency is not hidden).
    r0, r1, rw0, rw1 = rows
    c0, c1, cw0, cw1 = cols
    height, width = bgr.shape[0], bgr.shape[1]
    span = 3 * width
    wide = np.empty((2, maps.shape[1], span), np.float32)  # [r, n] × small row × interleaved BGR
    for q in numba.prange(maps.shape[1]):
        for m in range(6):
            src, dst, c = maps[m, q], wide[m // 3, q], m % 3
            for j in range(width):
                dst[3 * j + c] = torch_lerp(cw0[j], src[c0[j]], cw1[j], src[c1[j]])
    pixels, enhanced = bgr.reshape(height, span), out.reshape(height, span)
    for i in numba.prange(height):
        a, b = rw0[i], rw1[i]
        r_top, r_bottom, n_top, n_bottom = wide[0, r0[i]], wide[0, r1[i]], wide[1, r0[i]], wide[1, r1[i]]
        src, dst = pixels[i], enhanced[i]
        for t in range(span):
            r = torch_lerp(a, r_top[t], b, r_bottom[t])
            n = torch_lerp(a, n_top[t], b, n_bottom[t])
            x = np.float32(src[t]) / np.float32(255)
            for _ in range(CURVE_STEPS):
                x = x + n
                x = x + r * (x * x - x)
            x = min(max(x, np.float32(0)), np.float32(1))
            dst[t] = np.rint(x * np.float32(255)) if quantize else x


class SCT(Enhancer):
    """The authors' network in its tracking placement (its description and tags: :mod:`enhancers.sct`)."""

    peak_bytes_per_pixel = 31  # measured at full resolution (docs/memory.md)

    learned = True

    def __init__(self, weights: Optional[str] = None, device: str = "cpu", train_mode: bool = False,
                 seed: Optional[int] = None, channel_order: str = "bgr", fast: bool = True):
        super().__init__(device)
        self.weights = require_weights("sct", weights)
        if channel_order not in CHANNEL_ORDERS:
            raise ToolkitError(f"sct: channel_order must be one of {', '.join(CHANNEL_ORDERS)}, got {channel_order!r}")
        if seed is not None and not train_mode:
            raise ToolkitError("sct: seed draws the DropPaths of train_mode; it needs train_mode=True")
        self.channel_order = channel_order
        self.train_mode = bool(train_mode)
        # train mode draws DropPaths from its generator, whose state moves with every call: each
        # sequence starts from the seed, whichever process or order runs it
        self.reusable = not self.train_mode
        self.model = SCTNet()
        self.flushed_weights = load_sct(self.model, self.weights)
        self.model.train(self.train_mode).to(device)
        self.seed = seed
        if seed is not None:
            generator = torch.Generator(device=device)
            generator.manual_seed(int(seed))
            self.model.set_generator(generator)
        use_fast = fast and not self.train_mode and torch.device(device).type == "cpu" and onednn_available()
        self.fast = FastSCT(self.model) if use_fast else None

    @property
    def macs_per_call(self) -> int:
        """Multiply-adds of the network per image, whatever its size (the 128² core)."""
        return MACS

    def conv10_maps(self, x: torch.Tensor) -> torch.Tensor:
        """The network's six tanh maps (N×6×128×128) for ``x`` in the fed channel order."""
        with torch.inference_mode():
            if self.fast is not None and x.dtype == torch.float32 and x.device.type == "cpu":
                return self.fast.conv10_maps(x)
            return self.model.conv10_maps(x)

    def network_output(self, x: torch.Tensor) -> torch.Tensor:
        """The network's output for N×3×H×W ``x`` in [0, 1], in the fed channel order, not clamped: the
        faithful module in train mode or without the fast path, else the fast path's maps."""
        with torch.inference_mode():
            if self.fast is None:
                return self.model(x)
            return curve(x, maps_out(self.conv10_maps(x), tuple(x.shape[2:])))

    def enhance(self, bgr: np.ndarray) -> np.ndarray:
        if self.fast is not None:
            return self.enhance_frame(bgr, np.empty_like(bgr))
        out = self.network_output(self._network_input(bgr)).clamp(0, 1).mul(255.)
        if self.channel_order == "rgb":
            out = out.flip(1)
        return np.ascontiguousarray(torch.round(out)[0].permute(1, 2, 0).to("cpu", torch.uint8).numpy())

    def _network_input(self, bgr: np.ndarray) -> torch.Tensor:
        # the crop / 255 in float32, as the authors' torch.div(img, 255.), in the fed channel order
        pixels = torch.from_numpy(np.ascontiguousarray(bgr)).permute(2, 0, 1)[None].to(self.device)
        x = pixels.float().div_(255.)
        return x.flip(1) if self.channel_order == "rgb" else x

    def enhance_frame(self, bgr: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The fast path on uint8 H×W×3 BGR ``bgr`` into ``out`` (its shape; uint8: rounded as
        rint(clamp·255), float32: clamped to [0, 1]): the fast network's maps resized back to the
        frame and the 8 curve steps in one numba pass, bit for bit torch's ``maps_out`` + ``curve``."""
        if self.fast is None:
            raise ToolkitError("sct: enhance_frame is the fast path (CPU, eval mode, oneDNN)")
        if out.shape != bgr.shape or out.dtype not in (np.uint8, np.float32) or not out.flags.c_contiguous:
            raise ToolkitError(f"sct: out must be a contiguous uint8 or float32 array of the frame's shape {bgr.shape}")
        height, width = bgr.shape[:2]
        maps = self.conv10_maps(self._network_input(bgr))[0, :, PAD:PAD + CORE, PAD:PAD + CORE]
        if self.channel_order == "rgb":  # the maps of the network's R, G, B inputs, to B, G, R
            maps = maps[[2, 1, 0, 5, 4, 3]]
        _upsampled_steps(np.ascontiguousarray(bgr), np.ascontiguousarray(maps.numpy()), bilinear_taps(CORE, height),
                         bilinear_taps(CORE, width), out, out.dtype == np.uint8)
        return out

    def enhance_tensor(self, rgb: torch.Tensor) -> torch.Tensor:
        """N×3×H×W float RGB in [0, 1] → the same, clamped; fed to the network in ``channel_order``.
        Train mode feeds the batch as one call (its BatchNorm statistics are the batch's)."""
        if rgb.ndim != 4 or rgb.shape[1] != 3:
            raise ToolkitError(f"enhance_tensor expects N×3×H×W, got {tuple(rgb.shape)}")
        x = rgb.to(self.device, torch.float32)
        flip = self.channel_order == "bgr"
        out = self.network_output(x.flip(1) if flip else x)
        return (out.flip(1) if flip else out).clamp(0, 1).to(rgb.device, rgb.dtype)

    #: ONNX outputs (:mod:`enhancers.export`): the clamped image and the six maps at the input's size
    export_outputs = ("enhanced", "maps")

    def export_graph(self, dynamic: bool = False) -> torch.nn.Module:
        """``image`` (B×3×H×W RGB/255) → (enhanced, maps), the faithful module in eval mode with standard
        ONNX operators (Conv, ConvTranspose, LeakyRelu, MatMul, Softmax, LayerNormalization, Resize,
        reflect Pad); the channels are put in ``channel_order`` and back inside the graph."""
        if self.train_mode:
            raise ToolkitError("sct: train_mode draws random DropPaths per call; export the eval-mode network")
        return _ExportGraph(self.model, self.channel_order == "bgr")

    def __repr__(self) -> str:
        return (f"SCT(weights={self.weights!r}, train_mode={self.train_mode}, seed={self.seed}, "
                f"channel_order={self.channel_order!r}, fast={self.fast is not None})")


class _ExportGraph(torch.nn.Module):
    def __init__(self, model: SCTNet, bgr: bool):
        super().__init__()
        self.model, self.bgr = model, bgr

    def forward(self, image: torch.Tensor):
        x = image.flip(1) if self.bgr else image
        maps = maps_out(self.model.conv10_maps(x), tuple(x.shape[2:]))
        out = curve(x, maps)
        return (out.flip(1) if self.bgr else out).clamp(0, 1), maps
