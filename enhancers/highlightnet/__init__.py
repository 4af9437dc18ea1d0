"""HighlightNet (Dong et al., IROS 2022): its declaration; the enhancer is :mod:`.enhancer`, the
network :mod:`.model`, its CPU path :mod:`.fast`, its benchmark :mod:`.bench`."""

from __future__ import annotations

from enhancers.tags import NO_LICENCE, RAW, authors_tag
from toolkit.core.registry import ENHANCERS
from toolkit.core.sources import Source

RELEASE = Source(f"{RAW}/vision4robotics/HighlightNet/d5386a98c93e8c445f4c4120f4f822fc20926bdf/snapshots/Epoch99.pth",
                 "827789fec4daf4ca0b2cc704567d8b89b1a2875ce5e849ce55d47ba6e8cb9821", 70335, NO_LICENCE)

ENHANCERS.declare("highlightnet", "enhancers.highlightnet.enhancer:HighlightNet",
                  "HighlightNet (IROS 2022): a transformer-set curve v^(γ^r) − soft truncation, as UAV trackers' crops get it.",
                  tags={"authors": authors_tag("highlightnet", "official_Epoch99.pth",
                                               "the authors' released checkpoint (Epoch99)", RELEASE)},
                  extras={"export": True, "bench": "enhancers.highlightnet.bench:print_bench"})
