"""LDEnhancer (Yao, Fu et al., 2024): its declaration; the enhancer is :mod:`.enhancer`, the network
:mod:`.model`, its CPU path :mod:`.fast`, its benchmark :mod:`.bench`."""

from __future__ import annotations

from enhancers.base import TRACKING_MAP_SIZE
from enhancers.tags import NO_LICENCE, RAW, authors_tag
from toolkit.core.registry import ENHANCERS
from toolkit.core.sources import Source

RELEASE = Source(f"{RAW}/vision4robotics/LDEnhancer/d51d0295b0e6ab4afae7e02879bb84aeded9dcd3/LDEnhancer/snapshots/"
                 "Epoch66.pth", "14f72a7b2fff9c621d71dda9be047a1d3afd207328c28d9424ae4c048cc86acd", 175953, NO_LICENCE)

ENHANCERS.declare("ldenhancer", "enhancers.ldenhancer.enhancer:LDEnhancer",
                  "LDEnhancer (2024): light/content split at 1/16, cross-attention, 4 curve steps x + (e_i - s_i)(x² - x).",
                  tags={"authors": authors_tag("ldenhancer", "official_model.pth",
                                               "the authors' released checkpoint (Epoch66, their SOT_test's ckpt/model.pth)",
                                               RELEASE)},
                  defaults={"map_size": TRACKING_MAP_SIZE},
                  extras={"export": True, "bench": "enhancers.ldenhancer.bench:print_bench"})
