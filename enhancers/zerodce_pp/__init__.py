"""Zero-DCE++ (Li, Guo, Loy, TPAMI 2021): its declaration; the enhancer is :mod:`.enhancer`, the
network :mod:`.model`, its CPU path :mod:`.fast`, its benchmark :mod:`.bench`."""

from __future__ import annotations

from enhancers.tags import CC_BY_NC, RAW, authors_tag
from toolkit.core.registry import ENHANCERS
from toolkit.core.sources import Source

RELEASE = Source(f"{RAW}/Li-Chongyi/Zero-DCE_extension/09f202b690f82da939b8e6ec8535960ae97ad8bd/Zero-DCE++/"
                 "snapshots_Zero_DCE++/Epoch99.pth", "ca8855b90df9a80fa4195a831f33d3476b1964f787eb70602797c773067f3b84",
                 52395, CC_BY_NC)

ENHANCERS.declare("zerodce_pp", "enhancers.zerodce_pp.enhancer:ZeroDCEPP",
                  "Zero-DCE++ (TPAMI 2021): one curve map from a 1/12-resolution copy, 8 iterations x + r(x² − x).",
                  tags={"authors": authors_tag("zerodce_pp", "official_Epoch99.pth",
                                               "the authors' released checkpoint (Epoch99)", RELEASE)},
                  extras={"export": True, "bench": "enhancers.zerodce_pp.bench:print_bench"})
