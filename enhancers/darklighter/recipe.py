"""DarkLighter's training recipe for ``toolkit train``: the network it trains (the authors' ME-Net
layout, so the result loads as their checkpoint does) and how its losses are built."""

from __future__ import annotations

from typing import Optional

from enhancers.darklighter.model import MENet as model_class  # noqa: F401 (the recipe's network)


def make_loss(vgg_weights: Optional[str], loss_weights: str):
    """The five non-reference losses; the semantic one on VGG-16 relu4_3 (ImageNet weights when given)."""
    from enhancers.darklighter.losses import DarkLighterLoss, semantic_features

    return DarkLighterLoss(semantic_features(vgg_weights), loss_weights)
