"""Zero-DCE (Guo et al., CVPR 2020): its declaration; the enhancer and DCE-Net are :mod:`.enhancer`,
its training :mod:`.recipe` and :mod:`.losses`, its benchmark :mod:`.bench`."""

from __future__ import annotations

from enhancers.base import TRACKING_MAP_SIZE
from enhancers.tags import CC_BY_NC, RAW, authors_and_ours
from toolkit.core.registry import ENHANCERS
from toolkit.core.sources import Source

RELEASE = Source(f"{RAW}/Li-Chongyi/Zero-DCE/e0f4adc54d0f23348c4a9b84acc08fe8778d5bfd/Zero-DCE_code/snapshots/"
                 "Epoch99.pth", "a4395acb874f320375d9704997cef874eaaaaa26a1777ceb29a92b70f74c3612", 320017, CC_BY_NC)

ENHANCERS.declare("zerodce", "enhancers.zerodce.enhancer:ZeroDCE",
                  "Zero-DCE (CVPR 2020): 8 iterations of a pixel-wise quadratic curve, x + r(x² - x).",
                  tags=authors_and_ours("zerodce", "official_Epoch99.pth", "the authors' released checkpoint (Epoch99)",
                                        RELEASE),
                  defaults={"map_size": TRACKING_MAP_SIZE},
                  extras={"train": "enhancers.zerodce.recipe", "export": True,
                          "bench": "enhancers.zerodce.bench:print_bench"})
