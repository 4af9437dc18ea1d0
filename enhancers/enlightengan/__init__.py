"""EnlightenGAN (Jiang et al., IEEE TIP 2021): its declaration; the enhancer is :mod:`.enhancer`, the
generator and the authors' test pipeline :mod:`.model`, its CPU path :mod:`.fast`, its benchmark :mod:`.bench`."""

from __future__ import annotations

from enhancers.base import TRACKING_MAP_SIZE
from enhancers.tags import hand_placed_tag
from toolkit.core.registry import ENHANCERS
from toolkit.core.sources import Source

PUBLISHED = ("the authors publish 200_net_G_A.pth as a Google Drive download linked from the README of "
             "https://github.com/VITA-Group/EnlightenGAN")
RELEASE = Source.by_hand("200_net_G_A.pth", PUBLISHED, "see https://github.com/VITA-Group/EnlightenGAN: downloaded by "
                         "hand, not redistributed")

ENHANCERS.declare("enlightengan", "enhancers.enlightengan.enhancer:EnlightenGAN",
                  "EnlightenGAN (TIP 2021): attention-guided U-Net generator, output = x + A·G(x, A).",
                  tags={"authors": hand_placed_tag("enlightengan", "200_net_G_A.pth", PUBLISHED, RELEASE)},
                  defaults={"map_size": TRACKING_MAP_SIZE},
                  extras={"export": True, "bench": "enhancers.enlightengan.bench:print_bench"})
