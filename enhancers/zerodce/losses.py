"""Zero-DCE's four non-reference training losses, as the authors' code computes them.

Source: Li-Chongyi/Zero-DCE ``Zero-DCE_code/Myloss.py`` and ``lowlight_train.py``, written up in
``../shared/reference/README.md`` C.2 (no authors' code is reproduced). With Y the enhanced image,
I the low-light input and A the 24 curve maps of :class:`DCENet`:

* :func:`spatial_consistency` — L_spa: grey means of both images, 4×4 average pooled; at every
  pooled position the differences to the left, right, up and down neighbour (zero padding at the
  border, as the authors' padded 3×3 difference kernels); Σ over the 4 directions of
  (difference in Y − difference in I)², mean over positions and batch.
* :func:`exposure_control` — L_exp: grey mean, 16×16 average pooling, mean of (Y − 0.6)².
* :func:`colour_constancy` — L_col: channel means r̄, ḡ, b̄ per image;
  √((r̄−ḡ)⁴ + (r̄−b̄)⁴ + (b̄−ḡ)⁴), mean over the batch.
* :func:`illumination_smoothness` — L_tvA: 2 · (Σ vertical² / ((H−1)·W) + Σ horizontal² / (H·(W−1))) / B
  over all 24 maps.

:class:`ZeroDCELoss` sums them with the code's weights: tv 200, spa 1, col 5, exp 10.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from enhancers.darklighter.losses import total_variation

#: loss weights of Zero-DCE's ``lowlight_train.py``
CODE_WEIGHTS = {"tv": 200.0, "spa": 1.0, "col": 5.0, "exp": 10.0}
EXPOSURE_PATCH = 16  # L_exp(16, 0.6)
EXPOSURE_TARGET = 0.6
SPATIAL_REGION = 4


def _neighbour_differences(pooled: torch.Tensor) -> list[torch.Tensor]:
    """Each position minus its left, right, up and down neighbour, the outside taken as 0."""
    padded = F.pad(pooled, (1, 1, 1, 1))
    centre = padded[:, :, 1:-1, 1:-1]
    return [centre - padded[:, :, 1:-1, :-2], centre - padded[:, :, 1:-1, 2:],
            centre - padded[:, :, :-2, 1:-1], centre - padded[:, :, 2:, 1:-1]]


def spatial_consistency(enhanced: torch.Tensor, original: torch.Tensor, region: int = SPATIAL_REGION) -> torch.Tensor:
    """L_spa: mean over pooled positions of Σ_directions (ΔY − ΔI)² (symmetric in its arguments)."""
    pooled_y = F.avg_pool2d(enhanced.mean(1, keepdim=True), region)
    pooled_i = F.avg_pool2d(original.mean(1, keepdim=True), region)
    total = 0
    for dy, di in zip(_neighbour_differences(pooled_y), _neighbour_differences(pooled_i)):
        total = total + (dy - di) ** 2
    return total.mean()


def exposure_control(enhanced: torch.Tensor, patch: int = EXPOSURE_PATCH, target: float = EXPOSURE_TARGET) -> torch.Tensor:
    """L_exp: mean of (16×16 patch mean of the grey image − 0.6)²; no weight map."""
    return ((F.avg_pool2d(enhanced.mean(1, keepdim=True), patch) - target) ** 2).mean()


def colour_constancy(enhanced: torch.Tensor) -> torch.Tensor:
    """L_col: √((r̄−ḡ)⁴ + (r̄−b̄)⁴ + (b̄−ḡ)⁴) of the channel means, mean over the batch."""
    means = enhanced.mean((2, 3))
    r, g, b = means[:, 0], means[:, 1], means[:, 2]
    # clamp: √ has an infinite gradient at 0 (a grey crop), which would turn every weight into NaN;
    # the value changes by at most 1e-12 ** 0.5 = 1e-6, and only for (almost) grey crops
    return torch.sqrt(((r - g) ** 4 + (r - b) ** 4 + (b - g) ** 4).clamp_min(1e-12)).mean()


def illumination_smoothness(curves: torch.Tensor) -> torch.Tensor:
    """L_tvA of the 24 curve maps: twice DarkLighter's total variation (the authors' ``L_TV``)."""
    return 2 * total_variation(curves)


class ZeroDCELoss(nn.Module):
    """The weighted sum of Zero-DCE's four losses; ``forward`` returns each weighted term and ``total``."""

    def __init__(self):
        super().__init__()
        self.weights = dict(CODE_WEIGHTS)

    def describe(self) -> dict:
        return {"assignment": "code", "weights": self.weights}

    def forward(self, original: torch.Tensor, outputs: tuple) -> dict[str, torch.Tensor]:
        _, enhanced, curves = outputs
        terms = {"tv": illumination_smoothness(curves), "spa": spatial_consistency(enhanced, original),
                 "col": colour_constancy(enhanced), "exp": exposure_control(enhanced)}
        weighted = {k: self.weights[k] * v for k, v in terms.items()}
        weighted["total"] = sum(weighted.values())
        return weighted
