"""Zero-DCE's training recipe for ``toolkit train``: the DCE-Net it trains and its four losses."""

from __future__ import annotations

from typing import Optional

from enhancers.zerodce.enhancer import DCENet as model_class  # noqa: F401 (the recipe's network)
from toolkit.core.errors import ToolkitError


def make_loss(vgg_weights: Optional[str], loss_weights: str):
    from enhancers.zerodce.losses import ZeroDCELoss

    if vgg_weights:
        raise ToolkitError("--vgg-weights applies to darklighter only (Zero-DCE has no semantic loss)")
    if loss_weights != "code":
        raise ToolkitError("zerodce has only the authors' code weights (--loss-weights code)")
    return ZeroDCELoss()
