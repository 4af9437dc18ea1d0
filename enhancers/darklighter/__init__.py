"""DarkLighter (Ye et al., IROS 2021): ME-Net lights the tracker's patches by 8 gain/noise iterations.

Registered as ``darklighter``. Output conversion to uint8 clamps to [0, 1] first (the authors save
with ``torchvision.utils.save_image``, which clamps). Inputs whose long side exceeds ``map_size``
get their E/N maps estimated on a downscaled copy (see :mod:`enhancers.learned`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from enhancers.darklighter.model import MENet
from enhancers.learned import LearnedEnhancer
from toolkit.core.paths import SHARED_REFERENCE
from toolkit.core.weights import find_weights
from toolkit.core.registry import register_enhancer

__all__ = ["DarkLighter", "MENet"]


@register_enhancer("darklighter")
class DarkLighter(LearnedEnhancer):
    """DarkLighter ME-Net (IROS 2021): 8 illumination-gain and noise maps, S_i = (S_{i-1} - N_i) * E_i."""

    model_class = MENet
    training_recipe = "enhancers.darklighter.recipe"  # toolkit train: the network and its losses

    @classmethod
    def default_weights(cls) -> Optional[str]:
        return find_weights("TOOLKIT_DARKLIGHTER_WEIGHTS",
                            Path(__file__).resolve().parent / "weights" / "darklighter_toolkit.pth",
                            SHARED_REFERENCE / "darklighter" / "official_Epoch193.pth")
