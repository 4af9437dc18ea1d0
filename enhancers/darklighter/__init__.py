"""DarkLighter (Ye et al., IROS 2021): ME-Net lights the tracker's patches by 8 gain/noise iterations.

Registered as ``darklighter``. Output conversion to uint8 clamps to [0, 1] first (the authors save
with ``torchvision.utils.save_image``, which clamps). Inputs whose long side exceeds ``map_size``
get their E/N maps estimated on a bilinearly downscaled copy and upsampled back; the eight steps
are always applied at full resolution, so cost stays bounded on whole frames.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
import torch
import torch.nn.functional as F

from enhancers.base import Enhancer
from enhancers.darklighter.model import MENet, default_weights, load_weights, to_network_input
from toolkit.errors import ToolkitError
from toolkit.registry import register_enhancer

__all__ = ["DarkLighter", "MENet"]


@register_enhancer("darklighter")
class DarkLighter(Enhancer):
    """DarkLighter ME-Net (IROS 2021): 8 illumination-gain and noise maps, S_i = (S_{i-1} - N_i) * E_i."""

    learned = True

    def __init__(self, weights: Optional[str] = None, device: str = "cpu", map_size: Optional[int] = 320,
                 flush_denormals: bool = True):
        super().__init__(device)
        self.weights = weights or default_weights()
        if self.weights is None:
            raise ToolkitError("darklighter: no weights found; pass --enhancer-weights PATH "
                               "(e.g. the authors' Epoch193.pth)")
        self.map_size = map_size
        self.model = MENet()
        self.flushed_weights = load_weights(self.model, self.weights, flush_denormals)
        self.model.eval().to(device)

    @classmethod
    def availability(cls) -> tuple[bool, str]:
        return (True, "") if default_weights() else (False, "no weights found (--enhancer-weights)")

    @torch.inference_mode()
    def enhance_tensor(self, rgb: torch.Tensor) -> torch.Tensor:
        x = rgb.to(self.device, torch.float32)
        height, width = x.shape[-2:]
        scale = 1.0 if not self.map_size else self.map_size / max(height, width)
        if scale < 1.0:
            small = F.interpolate(x, scale_factor=scale, mode="bilinear", align_corners=False, antialias=True)
            gains, noise = self.model.maps(small)
            gains = F.interpolate(gains, size=(height, width), mode="bilinear", align_corners=False)
            noise = F.interpolate(noise, size=(height, width), mode="bilinear", align_corners=False)
            out = self.model.apply_maps(x, gains, noise)
        else:
            out = self.model(x)[0]
        return out.clamp_(0, 1).to(rgb.device, rgb.dtype)

    def enhance(self, bgr: np.ndarray) -> np.ndarray:
        out = self.enhance_tensor(to_network_input(bgr))[0]
        rgb = (out * 255.0).round_().to(torch.uint8).permute(1, 2, 0).cpu().numpy()
        return np.ascontiguousarray(rgb[:, :, ::-1])
