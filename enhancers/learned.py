"""What the learned enhancers (DarkLighter, Zero-DCE) share: checkpoint loading, tensor conversion,
and an Enhancer base that estimates per-pixel maps at a bounded resolution.

Both networks estimate per-pixel maps from the image and then apply them by a fixed iteration, so
a model exposes ``maps(x) -> tuple`` and ``apply_maps(x, *maps) -> image``. For inputs whose long
side exceeds ``map_size`` the maps come from a bilinearly downscaled copy and are upsampled back;
the iteration always runs at full resolution.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from enhancers.base import Enhancer
from toolkit.errors import ToolkitError

DENORMAL_FLUSH = 1e-30  # the released checkpoints hold ~20 K denormal weights (dead filters)
SHARED_REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference"


def read_state_dict(path: str | os.PathLike) -> dict:
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise ToolkitError("weights file not found", path) from None
    except Exception as exc:
        raise ToolkitError(f"not a torch weights file: {type(exc).__name__}: {exc}", path) from None
    if isinstance(data, dict) and isinstance(data.get("state_dict"), dict):
        data = data["state_dict"]
    if not isinstance(data, dict) or not all(isinstance(v, torch.Tensor) for v in data.values()):
        raise ToolkitError("expected a state dict (or {'state_dict': ...}) of tensors", path)
    return {k.removeprefix("module."): v for k, v in data.items()}


def load_weights(model: nn.Module, path: str | os.PathLike, flush_denormals: bool = True) -> int:
    """Load ``path`` strictly into ``model``; return how many tiny weights were flushed to zero.

    Flushing |w| < 1e-30 leaves the authors' golden outputs bit-identical and makes the CPU forward
    ~20–50× faster: denormal arithmetic is microcoded on x86 (``../shared/reference/README.md`` B.2).
    """
    state = read_state_dict(path)
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    wrong = [f"{k} {tuple(state[k].shape)} vs {tuple(own[k].shape)}" for k in own
             if k in state and state[k].shape != own[k].shape]
    if missing or unexpected or wrong:
        parts = []
        if missing:
            parts.append(f"missing {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}")
        if unexpected:
            parts.append(f"unexpected {', '.join(unexpected[:4])}{' ...' if len(unexpected) > 4 else ''}")
        if wrong:
            parts.append(f"shape {', '.join(wrong[:2])}")
        raise ToolkitError(f"weights do not fit {type(model).__name__}: {'; '.join(parts)}", path)
    flushed = 0
    state = {k: v.float() for k, v in state.items()}
    if flush_denormals:
        for k, v in state.items():
            tiny = v.abs() < DENORMAL_FLUSH
            flushed += int(tiny.sum())
            state[k] = torch.where(tiny, torch.zeros_like(v), v)
    model.load_state_dict(state, strict=True)
    return flushed


def to_network_input(bgr: np.ndarray) -> torch.Tensor:
    """uint8 BGR H×W×3 → 1×3×H×W float32 RGB/255 (float64 division then cast, as the authors' PIL path)."""
    rgb = (bgr[:, :, ::-1] / 255.0).astype(np.float32)
    return torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1)))[None]


def find_weights(env_var: str, ours: Path, authors: Path) -> Optional[str]:
    """``$env_var``, else our committed weights, else the authors' checkpoint in ../shared."""
    candidates = [Path(os.environ[env_var])] if os.environ.get(env_var) else []
    for path in candidates + [ours, authors]:
        if path.is_file():
            return str(path)
    return None


class LearnedEnhancer(Enhancer):
    """A torch model with ``maps``/``apply_maps``, its weights, and the bounded map resolution."""

    learned = True
    model_class: type[nn.Module]

    def __init__(self, weights: Optional[str] = None, device: str = "cpu", map_size: Optional[int] = 320,
                 flush_denormals: bool = True):
        super().__init__(device)
        self.weights = weights or self.default_weights()
        if self.weights is None:
            raise ToolkitError(f"{self.name}: no weights found; pass --enhancer-weights PATH")
        self.map_size = map_size
        self.model = self.model_class()
        self.flushed_weights = load_weights(self.model, self.weights, flush_denormals)
        self.model.eval().to(device)

    @classmethod
    def default_weights(cls) -> Optional[str]:
        raise NotImplementedError

    @classmethod
    def availability(cls) -> tuple[bool, str]:
        return (True, "") if cls.default_weights() else (False, "no weights found (--enhancer-weights)")

    @torch.inference_mode()
    def enhance_tensor(self, rgb: torch.Tensor) -> torch.Tensor:
        x = rgb.to(self.device, torch.float32)
        height, width = x.shape[-2:]
        scale = 1.0 if not self.map_size else self.map_size / max(height, width)
        if scale < 1.0:
            small = F.interpolate(x, scale_factor=scale, mode="bilinear", align_corners=False, antialias=True)
            maps = [F.interpolate(m, size=(height, width), mode="bilinear", align_corners=False)
                    for m in self.model.maps(small)]
        else:
            maps = self.model.maps(x)
        return self.model.apply_maps(x, *maps).clamp_(0, 1).to(rgb.device, rgb.dtype)

    def enhance(self, bgr: np.ndarray) -> np.ndarray:
        out = self.enhance_tensor(to_network_input(bgr))[0]
        rgb = (out * 255.0).round_().to(torch.uint8).permute(1, 2, 0).cpu().numpy()
        return np.ascontiguousarray(rgb[:, :, ::-1])
