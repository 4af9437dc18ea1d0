"""ME-Net of DarkLighter (Ye et al., IROS 2021) exactly as the authors released it, and its loading.

conv1 3→32, conv2 32→32, conv3/conv4/conv5 64→32 on the concatenations [1,2], [2,3], [3,4]; all 3×3,
stride 1, padding 1, ReLU. Two heads 64→8 on [4,5] with tanh: gain maps E_i = 1 + tanh(conv7) and
noise maps N_i = tanh(conv8). Eight iterations S_i = (S_{i−1} − N_i)·E_i on the RGB/255 input, one
map per iteration shared by R, G and B. Module and key names (``e_conv1`` … ``e_conv5``, ``e_conv7``,
``e_conv8``; no ``e_conv6``) are the authors', so their ``Epoch193.pth`` loads with ``strict=True``.
"""

from __future__ import annotations

import os
from typing import Optional

import torch
import torch.nn.functional as F
from torch import nn

from toolkit.errors import ToolkitError

ITERATIONS = 8
DENORMAL_FLUSH = 1e-30  # the released weights hold ~23.6 K denormals (dead filters); see load_state_dict


class MENet(nn.Module):
    def __init__(self, width: int = 32):
        super().__init__()
        self.e_conv1 = nn.Conv2d(3, width, 3, 1, 1)
        self.e_conv2 = nn.Conv2d(width, width, 3, 1, 1)
        self.e_conv3 = nn.Conv2d(2 * width, width, 3, 1, 1)
        self.e_conv4 = nn.Conv2d(2 * width, width, 3, 1, 1)
        self.e_conv5 = nn.Conv2d(2 * width, width, 3, 1, 1)
        self.e_conv7 = nn.Conv2d(2 * width, ITERATIONS, 3, 1, 1)
        self.e_conv8 = nn.Conv2d(2 * width, ITERATIONS, 3, 1, 1)

    def maps(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Gain maps E = 1 + tanh(·) and noise maps N = tanh(·), each B×8×H×W."""
        x1 = F.relu(self.e_conv1(x))
        x2 = F.relu(self.e_conv2(x1))
        x3 = F.relu(self.e_conv3(torch.cat([x1, x2], 1)))
        x4 = F.relu(self.e_conv4(torch.cat([x2, x3], 1)))
        x5 = F.relu(self.e_conv5(torch.cat([x3, x4], 1)))
        head = torch.cat([x4, x5], 1)
        return 1 + torch.tanh(self.e_conv7(head)), torch.tanh(self.e_conv8(head))

    @staticmethod
    def apply_maps(x: torch.Tensor, gains: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        for i in range(ITERATIONS):
            x = (x - noise[:, i:i + 1]) * gains[:, i:i + 1]
        return x

    def forward(self, x: torch.Tensor):
        """(enhanced image, gain maps, noise maps); the image is not clamped, as the authors'."""
        gains, noise = self.maps(x)
        return self.apply_maps(x, gains, noise), gains, noise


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


def to_network_input(bgr) -> torch.Tensor:
    """uint8 BGR H×W×3 → 1×3×H×W float32 RGB/255 (float64 division then cast, as the authors' PIL path)."""
    import numpy as np

    rgb = (bgr[:, :, ::-1] / 255.0).astype(np.float32)
    return torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1)))[None]


def default_weights() -> Optional[str]:
    """Our weights beside this module, else ``$TOOLKIT_DARKLIGHTER_WEIGHTS``, else the authors' in ../shared."""
    from pathlib import Path

    here = Path(__file__).resolve().parent
    candidates = [here / "weights" / "darklighter_toolkit.pth"]
    if os.environ.get("TOOLKIT_DARKLIGHTER_WEIGHTS"):
        candidates.insert(0, Path(os.environ["TOOLKIT_DARKLIGHTER_WEIGHTS"]))
    candidates.append(here.parents[2] / "shared" / "reference" / "darklighter" / "official_Epoch193.pth")
    for path in candidates:
        if path.is_file():
            return str(path)
    return None
