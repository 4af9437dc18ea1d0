"""SCT (Ye et al., IEEE RA-L 2022): its declaration; the enhancer is :mod:`.enhancer`, the network
:mod:`.model`, its CPU path :mod:`.fast`, its benchmark :mod:`.bench`."""

from __future__ import annotations

from enhancers.tags import NO_LICENCE, hand_placed_tag
from toolkit.core.registry import ENHANCERS
from toolkit.core.sources import Source

RELEASE = Source.by_hand("model_latest.pth", "the authors' repository lists model_latest.pth (about 31.7 MB) at "
                         "https://github.com/vision4robotics/SCT/blob/main/SCT/log/SCT/models/model_latest.pth "
                         "(download it by hand)", NO_LICENCE)

ENHANCERS.declare("sct", "enhancers.sct.enhancer:SCT",
                  "SCT (RA-L 2022): U-Net with spatial and channel window transformers on a 112² copy, 8 curve steps.",
                  tags={"authors": hand_placed_tag("sct", "model_latest.pth",
                                                   "the authors' model_latest.pth, downloaded by hand", RELEASE)},
                  extras={"export": True, "bench": "enhancers.sct.bench:print_bench"})
