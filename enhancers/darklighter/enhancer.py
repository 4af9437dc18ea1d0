"""DarkLighter (Ye et al., IROS 2021): ME-Net lights the tracker's patches by 8 gain/noise iterations.

Registered as ``darklighter``. Output conversion to uint8 clamps to [0, 1] first (the authors save
with ``torchvision.utils.save_image``, which clamps). Inputs whose long side exceeds ``map_size``
get their E/N maps estimated on a downscaled copy (see :mod:`enhancers.learned`). Weights: its tags
``darklighter.authors`` (the default) and ``darklighter.synthdark_s350``, declared in
:mod:`enhancers.darklighter`, or any file given as ``weights``.
"""

from __future__ import annotations

from enhancers.darklighter.model import MENet
from enhancers.learned import LearnedEnhancer

__all__ = ["DarkLighter", "MENet"]


class DarkLighter(LearnedEnhancer):
    """ME-Net's maps lighting the image in 8 gain/noise steps (description, tags: :mod:`enhancers.darklighter`)."""

    peak_bytes_per_pixel = 670  # measured at full resolution (docs/memory.md)

    model_class = MENet
