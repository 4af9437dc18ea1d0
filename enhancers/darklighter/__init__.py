"""DarkLighter (Ye et al., IROS 2021): its declaration; the enhancer is :mod:`.enhancer`, ME-Net
:mod:`.model`, its training :mod:`.recipe` and :mod:`.losses`, its benchmark :mod:`.bench`."""

from __future__ import annotations

from enhancers.base import TRACKING_MAP_SIZE
from enhancers.tags import NO_LICENCE, RAW, authors_and_ours
from toolkit.core.registry import ENHANCERS
from toolkit.core.sources import Source

RELEASE = Source(f"{RAW}/vision4robotics/DarkLighter/e8658f446c54264981c02c06a6e10b668fd066bc/snapshots/Epoch193.pth",
                 "da720ff9f8965fa4795793b435b643ae685e9735e777f67d71f1283e73ad04d2", 304045, NO_LICENCE)

ENHANCERS.declare("darklighter", "enhancers.darklighter.enhancer:DarkLighter",
                  "DarkLighter ME-Net (IROS 2021): 8 illumination-gain and noise maps, S_i = (S_{i-1} - N_i) * E_i.",
                  tags=authors_and_ours("darklighter", "official_Epoch193.pth",
                                        "the authors' released checkpoint (Epoch193)", RELEASE),
                  defaults={"map_size": TRACKING_MAP_SIZE},
                  extras={"train": "enhancers.darklighter.recipe", "export": True,
                          "bench": "enhancers.darklighter.bench:print_bench"})
