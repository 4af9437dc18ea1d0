"""What the learned enhancers (DarkLighter, Zero-DCE) share: checkpoint loading, tensor conversion,
and an Enhancer base that estimates per-pixel maps at a bounded resolution.

Both networks estimate per-pixel maps from the image and then apply them by a fixed iteration, so
a model exposes ``maps(x) -> tuple`` and ``apply_maps(x, *maps) -> image``. For inputs whose long
side exceeds ``map_size`` the maps come from a bilinearly downscaled copy and are upsampled back;
the iteration always runs at full resolution. On the CPU fast path a uint8 frame with bounded maps
never materialises the upsampled maps: a model's ``apply_maps_bgr`` interpolates them per pixel
inside the iteration kernel (:func:`apply_upsampled_maps`, :func:`bilinear_taps`).
"""

from __future__ import annotations

from typing import Annotated, Optional

import numba
import numpy as np
import torch
import torch.nn.functional as F
from numba import types
from numba.extending import intrinsic
from torch import nn

from enhancers.base import MAP_SIZE_RANGE, TRACKING_MAP_SIZE, Enhancer, require_weights
from toolkit.core.weights import load_weights
from toolkit.core.errors import ToolkitError

BACKENDS = ("torch", "onnxruntime")  # who estimates the maps; the iterations are ours (torch or numba)


@numba.njit(cache=True, parallel=True, nogil=True)
def _rgb_planes(bgr, out):
    for i in numba.prange(bgr.shape[0]):
        for c in range(3):
            for j in range(bgr.shape[1]):
                out[2 - c, i, j] = np.float32(bgr[i, j, c] / 255.0)


def to_network_input(bgr: np.ndarray) -> torch.Tensor:
    """uint8 BGR H×W×3 → 1×3×H×W float32 RGB/255 (float64 division then cast, as the authors' PIL path)."""
    out = np.empty((3, *bgr.shape[:2]), np.float32)
    _rgb_planes(bgr, out)
    return torch.from_numpy(out)[None]


@intrinsic
def fused_multiply_add(typingctx, a, b, c):
    """``a·b + c`` on float32 rounded once (llvm.fma), as torch's CPU kernels, compiled with the
    multiply-adds contracted, compute it; numba without fastmath never contracts on its own."""
    if not all(t == types.float32 for t in (a, b, c)):
        return None
    return types.float32(types.float32, types.float32, types.float32), \
        lambda context, builder, signature, args: builder.fma(*args)


@numba.njit(inline="always")
def torch_lerp(w0, p, w1, q):
    """One axis of torch's CPU bilinear interpolation, bit for bit: ``fma(w0, p, w1·q)`` (its
    upsample kernel interpolates the columns within each of the two rows, then the two rows).
    Measured equal on NCHW float32 maps at one and two threads (torch 2.13); torch's own result for
    a 3-channel image resized on one thread differs from its two-thread one by an ulp."""
    return fused_multiply_add(w0, p, w1 * q)


def bilinear_taps(in_size: int, out_size: int) -> tuple[np.ndarray, ...]:
    """Source indices ``i0, i1`` and weights ``w0, w1`` of each output row (or column) of torch's
    bilinear upsampling with ``align_corners=False`` and an explicit output size, in its float32
    arithmetic: src = max((dst + ½)·in/out − ½, 0), i0 = ⌊src⌋, i1 = min(i0 + 1, in − 1). The scale
    is float32 and src is rounded once, as a fused multiply-add: that reproduces torch 2.x's CPU
    output to 6e-8, where rounding the product first is off by up to 3e-6 at 540 rows."""
    scale = np.float64(np.float32(in_size) / np.float32(out_size))
    src = np.maximum(scale * (np.arange(out_size) + 0.5) - 0.5, 0).astype(np.float32)
    i0 = np.floor(src).astype(np.int64)
    w1 = np.clip(src - i0.astype(np.float32), 0, 1).astype(np.float32)
    i1 = np.where(i0 < in_size - 1, i0 + 1, i0)
    return i0, i1, np.float32(1) - w1, w1


@numba.njit(inline="always")
def upsample_and_iterate(steps, bgr, maps, rows, cols, out, quantize):
    """The body of a model's upsampling kernel, inlined into it: K×h×w low-resolution ``maps``
    resized bilinearly to the frame bit for bit as torch's (``rows``/``cols`` from
    :func:`bilinear_taps`, :func:`torch_lerp`), then ``steps(values, pixel)`` on each frame row,
    clamped; ``quantize``: ×255, rounded. ``values`` is the row's 3×W B, G, R planes (each uint8 / 255
    in float64, then float32, as the authors' PIL path), changed in place; ``pixel`` the K×W maps at
    the row's pixels. Each small row is resized along the columns once (h rows of index gathers, not
    H) and each stage is a contiguous sweep over a row, so that ``steps`` can run the row's values
    side by side: their iterations are serial chains that one pixel at a time waits on.

    Each model wraps it in its own ``@numba.njit(cache=True, parallel=True)`` function naming its
    ``steps`` (:func:`apply_upsampled_maps` takes that wrapper): numba never caches a function that
    takes a function as an argument, so one shared kernel recompiled in every process (≈ 2.7 s)."""
    r0, r1, rw0, rw1 = rows
    c0, c1, cw0, cw1 = cols
    count, height, width = maps.shape[0], bgr.shape[0], bgr.shape[1]
    wide = np.empty((maps.shape[1], count, width), np.float32)  # small row × map × frame column
    for q in numba.prange(maps.shape[1]):
        for k in range(count):
            src, dst = maps[k, q], wide[q, k]
            for j in range(width):
                dst[j] = torch_lerp(cw0[j], src[c0[j]], cw1[j], src[c1[j]])
    for i in numba.prange(height):
        a, b = rw0[i], rw1[i]
        top, bottom = wide[r0[i]], wide[r1[i]]
        pixel = np.empty((count, width), np.float32)
        for k in range(count):
            for j in range(width):
                pixel[k, j] = torch_lerp(a, top[k, j], b, bottom[k, j])
        values = np.empty((3, width), np.float32)
        for j in range(width):
            for c in range(3):
                values[c, j] = np.float32(bgr[i, j, c] / 255.0)
        steps(values, pixel)
        for j in range(width):
            for c in range(3):
                v = min(max(values[c, j], np.float32(0)), np.float32(1))
                out[i, j, c] = np.rint(v * np.float32(255)) if quantize else v


@numba.njit(inline="always")
def quadratic_curve_row(v, curves, first):
    """Zero-DCE's curve x ← x + r·(x² − x) (x·x is torch.pow(x, 2)) on one channel's row ``v`` in
    place, once per map ``curves[first], curves[first + 3], …`` (one map row per step): the steps
    of the models whose maps hold one value per step and channel, channels interleaved by three."""
    for k in range(first, curves.shape[0], 3):
        r = curves[k]
        for j in range(v.shape[0]):
            x = v[j]
            v[j] = x + r[j] * (x * x - x)


def apply_upsampled_maps(kernel, bgr: np.ndarray, maps: tuple, out: np.ndarray) -> np.ndarray:
    """A model's iteration on uint8 BGR ``bgr`` with its low-resolution ``maps`` (1×K_i×h×w tensors)
    upsampled bilinearly on the fly, clamped to [0, 1]; into ``out`` (H×W×3 BGR: uint8 ×255 rounded,
    or float32). ``kernel(bgr, maps, rows, cols, out, quantize)`` is the model's cached numba
    function calling :func:`upsample_and_iterate` with its iteration of one frame row. Equals
    ``upsample_maps`` + ``apply_maps`` with torch's bilinear resize, whose arithmetic it repeats."""
    small = np.ascontiguousarray(torch.cat([m[0] for m in maps], 0).cpu().numpy(), np.float32)
    kernel(bgr, small, bilinear_taps(small.shape[1], bgr.shape[0]), bilinear_taps(small.shape[2], bgr.shape[1]),
           out, out.dtype == np.uint8)
    return out


class LearnedEnhancer(Enhancer):
    """A torch model with ``maps``/``apply_maps``, its weights, and the bounded map resolution.

    ``self.model`` is the faithful network (the authors' state-dict keys, for loading and training);
    ``enhance``/``enhance_tensor`` estimate the maps with ``self.fast``, a pruned and fused copy built
    from it at load time (:class:`FastConvGraph`), unless ``fast=False``. The model supplies
    ``conv_graph()``, ``map_outputs``, ``map_names`` and ``maps_from_outputs(*outputs)``.

    ``backend="onnxruntime"`` estimates the maps with onnxruntime instead, on ``onnx_model`` (a file
    from ``toolkit export --dynamic-size``) or on an export of these weights made once in the cache
    (:mod:`enhancers.export`); upsampling and the iterations stay as on the torch backend.
    """

    learned = True
    model_class: type[nn.Module]

    def __init__(self, weights: Optional[str] = None, device: str = "cpu",
                 map_size: Annotated[Optional[int], MAP_SIZE_RANGE] = TRACKING_MAP_SIZE,
                 flush_denormals: bool = True, fast: bool = True, backend: str = "torch",
                 onnx_model: Optional[str] = None):
        super().__init__(device)
        self.weights = require_weights(self.name, weights)
        self.map_size = map_size
        self.model = self.model_class()
        self.flushed_weights = load_weights(self.model, self.weights, flush_denormals)
        self.model.eval().to(device)
        self.fast = FastConvGraph(self.model.conv_graph(), self.model.map_outputs).to(device) if fast else None
        if backend not in BACKENDS:
            raise ToolkitError(f"{self.name}: unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
        if onnx_model and backend != "onnxruntime":
            raise ToolkitError(f"{self.name}: an ONNX model needs backend onnxruntime")
        self.backend = backend
        self.onnx_maps = None
        if backend == "onnxruntime":
            from enhancers.export import OnnxRuntimeMaps

            if self.fast is None and not onnx_model:
                raise ToolkitError(f"{self.name}: backend onnxruntime exports the pruned path (fast=True)")
            self.onnx_maps = OnnxRuntimeMaps(self, onnx_model)

    def maps(self, x: torch.Tensor) -> tuple:
        """The model's maps for ``x``: onnxruntime's, else the fast path's when there is one."""
        if self.onnx_maps is not None:
            return self.onnx_maps(x)
        if self.fast is None:
            return self.model.maps(x)
        return self.model.maps_from_outputs(*self.fast(x))

    def map_scale(self, height: int, width: int) -> float:
        """The factor (< 1 when bounded) by which the maps' input is downscaled from the image's."""
        return 1.0 if not self.map_size else self.map_size / max(height, width)

    @staticmethod
    def downscale(x: torch.Tensor, scale: float) -> torch.Tensor:
        return F.interpolate(x, scale_factor=scale, mode="bilinear", align_corners=False, antialias=True)

    @torch.inference_mode()
    def enhance_tensor(self, rgb: torch.Tensor) -> torch.Tensor:
        x = rgb.to(self.device, torch.float32)
        height, width = x.shape[-2:]
        scale = self.map_scale(height, width)
        if scale < 1.0:
            maps = self.upsample_maps(self.maps(self.downscale(x, scale)), (height, width))
        else:
            maps = self.maps(x)
        if self.fast is not None and hasattr(self.model, "apply_maps_"):
            return self.model.apply_maps_(x.clone(), *maps).clamp_(0, 1).to(rgb.device, rgb.dtype)
        return self.model.apply_maps(x, *maps).clamp_(0, 1).to(rgb.device, rgb.dtype)

    def upsample_maps(self, maps: tuple, size: tuple[int, int]) -> list[torch.Tensor]:
        """Bilinear upsampling of the maps to ``size``; on the fast path in channels-last layout
        (~4× faster than NCHW on CPU for 8-channel maps; differs by float rounding, ~2e-7)."""
        if self.fast is None:
            return [F.interpolate(m, size=size, mode="bilinear", align_corners=False) for m in maps]
        # Each map upsampled separately in channels-last: the results stay channels-last (no NCHW
        # transposition of 16 full-size maps), which the models' in-place ``apply_maps_`` takes.
        return [F.interpolate(m.contiguous(memory_format=torch.channels_last), size=size, mode="bilinear",
                              align_corners=False) for m in maps]

    def enhance(self, bgr: np.ndarray, fuse: bool = True) -> np.ndarray:
        x = to_network_input(bgr)
        scale = self.map_scale(*bgr.shape[:2])
        if (fuse and scale < 1.0 and self.fast is not None and torch.device(self.device).type == "cpu"
                and hasattr(self.model, "apply_maps_bgr")):
            # Bounded maps on the CPU: upsampling fused into the iteration (~2× faster at 960×540;
            # the same arithmetic as upsample_maps + apply_maps_ up to float rounding, ~5e-7).
            with torch.inference_mode():
                maps = self.maps(self.downscale(x, scale))
            return self.model.apply_maps_bgr(bgr, maps, np.empty_like(bgr))
        out = self.enhance_tensor(x)[0]
        rgb = (out * 255.0).round_().to(torch.uint8).permute(1, 2, 0).cpu().numpy()
        return np.ascontiguousarray(rgb[:, :, ::-1])


# --- inference-only fast path --------------------------------------------------------------------

DEAD_WEIGHT = 1e-20  # a filter whose every |w| is below this contributes < 1e-20 · |input|: pruned


def _mkldnn_conv_available() -> bool:
    try:
        return torch.backends.mkldnn.is_available() and hasattr(torch.ops.mkldnn, "_convolution_pointwise")
    except Exception:
        return False


class _ParsedGraph:
    """A ``(name, conv, inputs, act)`` list as dicts by node name: float32 ``(weight, bias)``, inputs,
    activation, and the channel width of every node (``"x"``, the network input, included)."""

    def __init__(self, graph: list):
        self.convs = {name: (conv.weight.detach().float(), conv.bias.detach().float()) for name, conv, _, _ in graph}
        self.inputs = {name: list(ins) for name, _, ins, _ in graph}
        self.acts = {name: act for name, _, _, act in graph}
        self.width = {"x": graph[0][1].in_channels, **{name: w.shape[0] for name, (w, _) in self.convs.items()}}

    def columns(self, node: str, src: str) -> slice:
        """The input-channel columns of ``node``'s weight that read ``src``."""
        start = 0
        for i in self.inputs[node]:
            if i == src:
                return slice(start, start + self.width[i])
            start += self.width[i]
        raise KeyError(src)


class FastConvGraph(nn.Module):
    """Inference-only copy of a 3×3 conv network's map estimator: dead channels pruned, layers fused.

    ``graph`` is a list of ``(name, conv, inputs, act)`` in evaluation order: ``conv`` is applied to
    the channel concatenation of ``inputs`` (``"x"`` is the network input), then ``act`` (``"relu"``,
    ``"tanh"``, ``"sigmoid"`` or ``None``). ``outputs`` name the nodes whose (unpruned) results ``forward`` returns,
    in order, as contiguous NCHW tensors.

    Pruning, done once here from the loaded (flushed) weights; the faithful module is not touched:

    * an output channel of a ReLU layer whose filter is dead (every |w| < 1e-20) and whose relu(bias)
      is 0 is 0 everywhere up to 1e-20·|input| — removed, with its columns in every consumer;
    * a channel no consumer reads with a weight ≥ 1e-20 is removed (iterated to a fixed point);
    * a dead filter with relu(bias) > 0 gives a constant map, and a constant map seen through zero
      padding is not constant at the border pixels of the next 3×3 conv, so folding it into the next
      biases would be wrong there: such channels are kept (``constant_kept`` counts them; 0 for both
      released checkpoints, whose dead filters all have bias ≤ 0 once denormals are flushed).

    Execution on CPU with oneDNN: channels-last activations, ReLU fused into the convolution, and no
    concatenation: conv([a, b]) = conv_b(b) + conv_a(a) with the sum and the ReLU done by oneDNN's
    post-ops (the concatenations cost ~15 % of the plain forward). Consecutive nodes with the same
    inputs and activation (DarkLighter's two heads) run as one convolution. Elsewhere (no oneDNN, or
    CUDA) the pruned layers run as ordinary ``F.conv2d`` on concatenations. Outputs differ from the
    faithful module only by float32 summation order (~1e-7).

    ``output_multiple`` > 1 gives each output node zero filters up to a multiple of that many
    channels, returned with it (the first channels are the node's): oneDNN's AVX2 kernels block
    output channels by 8, and LDEnhancer's 12-channel head ran at ~60 % of the speed per
    multiply-add of the same convolution with 16.
    """

    def __init__(self, graph: list, outputs: list[str], output_multiple: int = 1):
        super().__init__()
        self.outputs = list(outputs)
        self.output_multiple = output_multiple
        parsed = _ParsedGraph(graph)
        live, self.constant_kept = self._drop_dead_filters(parsed)
        self._drop_unread_channels(parsed, live)
        self.live = {name: int(mask.sum()) for name, mask in live.items()}
        self.widths = parsed.width
        self.macs_per_pixel = sum(9 * self.live[n] * sum(self.live[i] for i in parsed.inputs[n]) for n in parsed.convs)
        self.full_macs_per_pixel = sum(w.numel() for w, _ in parsed.convs.values())
        self.steps = self._fused_steps(parsed, live)  # (output names, widths, inputs, [weight per input], bias, act)
        self.oneDNN = _mkldnn_conv_available()
        self._register_weights()

    def _drop_dead_filters(self, graph: "_ParsedGraph") -> tuple[dict, int]:
        """Live-channel masks with the dead ReLU filters of zero relu(bias) removed, and how many dead
        filters with relu(bias) > 0 are kept (constant maps, see the class docstring)."""
        live = {name: torch.ones(n, dtype=torch.bool) for name, n in graph.width.items()}
        constant_kept = 0
        for name, (w, b) in graph.convs.items():
            if name in self.outputs or graph.acts[name] != "relu":
                continue
            dead = w.abs().amax((1, 2, 3)) < DEAD_WEIGHT
            live[name] &= ~(dead & (b <= 0))
            constant_kept += int((dead & (b > 0)).sum())
        return live, constant_kept

    def _drop_unread_channels(self, graph: "_ParsedGraph", live: dict) -> None:
        """Clear (in ``live``) the channels that no live output of any consumer reads, to a fixed point."""
        changed = True
        while changed:
            changed = False
            for src in graph.convs:
                if src in self.outputs:
                    continue
                read = torch.zeros(graph.width[src], dtype=torch.bool)
                for node, (w, _) in graph.convs.items():
                    if src in graph.inputs[node]:
                        read |= w[live[node]][:, graph.columns(node, src)].abs().amax((0, 2, 3)) >= DEAD_WEIGHT
                if not torch.equal(live[src] & read, live[src]):
                    live[src] &= read
                    changed = True

    def _fused_steps(self, graph: "_ParsedGraph", live: dict) -> list:
        """Pruned weights split per input; consecutive output heads with equal inputs and activation
        merged into one step."""
        steps: list = []
        for name, (w, b) in graph.convs.items():
            rows = live[name].nonzero().flatten()
            parts = [w[rows][:, graph.columns(name, i)][:, live[i].nonzero().flatten()] for i in graph.inputs[name]]
            prev = steps[-1] if steps else None
            if prev is not None and prev[2] == graph.inputs[name] and prev[5] == graph.acts[name] \
                    and name in self.outputs and all(n in self.outputs for n in prev[0]):
                prev[0].append(name)
                prev[1].append(len(rows))
                prev[3][:] = [torch.cat([p, q]) for p, q in zip(prev[3], parts)]
                prev[4].data = torch.cat([prev[4], b[rows]])
                continue
            steps.append(([name], [len(rows)], graph.inputs[name], parts, b[rows].clone(), graph.acts[name]))
        for k, (names, widths, inputs, parts, bias, act) in enumerate(steps):
            extra = -len(bias) % self.output_multiple
            if extra and names[0] in self.outputs:
                if len(names) > 1:
                    raise ValueError("output_multiple pads single output nodes, not merged heads")
                parts = [torch.cat([p, p.new_zeros(extra, *p.shape[1:])]) for p in parts]
                steps[k] = (names, widths, inputs, parts, torch.cat([bias, bias.new_zeros(extra)]), act)
        return steps

    def _register_weights(self) -> None:
        """The steps' weights as buffers ``w{step}_{input}`` (channels-last for oneDNN) and ``b{step}``."""
        layout = torch.channels_last if self.oneDNN else torch.contiguous_format
        for k, (_, _, _, parts, bias, _) in enumerate(self.steps):
            for j, p in enumerate(parts):
                self.register_buffer(f"w{k}_{j}", p.contiguous(memory_format=layout))
            self.register_buffer(f"b{k}", bias.contiguous())

    def _weights(self, k: int) -> list[torch.Tensor]:
        return [getattr(self, f"w{k}_{j}") for j in range(len(self.steps[k][2]))]

    def forward(self, x: torch.Tensor, portable: bool = False, contiguous: bool = True) -> list[torch.Tensor]:
        """The map outputs; ``portable`` uses only standard operators (``F.conv2d``, for ONNX export);
        ``contiguous=False`` leaves them in the layout they were computed in (channels-last on oneDNN)."""
        use_onednn = self.oneDNN and not portable and x.device.type == "cpu" and x.dtype == torch.float32 \
            and not torch.is_grad_enabled()
        values = {"x": x.contiguous(memory_format=torch.channels_last) if use_onednn else x}
        for k, (names, widths, ins, _, _, act) in enumerate(self.steps):
            weights, bias = self._weights(k), getattr(self, f"b{k}")
            if use_onednn:
                y = self._onednn(values, ins, weights, bias, act)
            else:
                y = F.conv2d(torch.cat([values[i] for i in ins], 1) if len(ins) > 1 else values[ins[0]],
                             torch.cat(weights, 1), bias, padding=1)
                y = torch.relu(y) if act == "relu" else _UNFUSED[act](y) if act in _UNFUSED else y
            if len(names) == 1:
                values[names[0]] = y
            else:
                for name, part in zip(names, torch.split(y, widths, 1)):
                    values[name] = part
        return [values[name].contiguous() if contiguous else values[name] for name in self.outputs]

    @staticmethod
    def _onednn(values: dict, ins: list, weights: list, bias: torch.Tensor, act: Optional[str]) -> torch.Tensor:
        one, pad = [1, 1], [1, 1]
        fused = act if act == "relu" else None  # oneDNN's binary conv takes no tanh or sigmoid post-op
        if len(ins) == 1:
            y = torch.ops.mkldnn._convolution_pointwise(values[ins[0]], weights[0], bias, pad, one, one, 1,
                                                        fused or "none", [], "")
        else:
            # First input with the bias and no activation, then each further input's convolution
            # adds the running sum as a post-op; the last one also applies the ReLU.
            y = torch.ops.mkldnn._convolution_pointwise(values[ins[0]], weights[0], bias, pad, one, one, 1,
                                                        "none", [], "")
            for j in range(1, len(ins)):
                last = j == len(ins) - 1
                y = torch.ops.mkldnn._convolution_pointwise.binary(
                    values[ins[j]], y, weights[j], None, pad, one, one, 1, "add", None,
                    fused if last else None, [], "")
        if act == "tanh":
            return y.tanh_()  # y is the convolution's own fresh output
        return _UNFUSED[act](y) if act in _UNFUSED else y


#: the activations FastConvGraph applies after the convolution rather than as oneDNN post-ops
_UNFUSED = {"tanh": torch.tanh, "sigmoid": torch.sigmoid}
