"""DiMP50 (Bhat et al., ICCV 2019) and PrDiMP50 (Danelljan et al., CVPR 2020), faithful to pytracking:
their declarations (torch-free); the trackers are :mod:`.tracker`.

Both need the authors' checkpoint (``--tracker-weights PATH`` or ``$TOOLKIT_WEIGHTS``; pytracking's
MODEL_ZOO publishes ``dimp50.pth`` / ``prdimp50.pth``). The package: :mod:`.network` (DiMPnet in the
checkpoint layout), :mod:`.prroi` (precise RoI pooling), :mod:`.optim` (filter optimisers),
:mod:`.sampling` (patches and augmentations), :mod:`.params` (the two parameter files),
:mod:`.tracker` (the tracking procedure), :mod:`.weights` (checkpoint loading), :mod:`.fast` (fused
conv+BN backbone).
"""

from __future__ import annotations

from functools import partial

from toolkit.core.registry import TRACKERS


def availability(name: str) -> tuple[bool, str]:
    """Whether ``name``'s checkpoint is here (looking at files only), and where to put one if not."""
    from pathlib import Path

    from toolkit.core.cache import cache_path
    from trackers.dimp.weights import MODEL_ZOO, ZOO_NAMES, find_checkpoint

    found = find_checkpoint(None, name)
    if found and Path(found).is_file():
        return True, ""
    # the zoo's files are drive downloads (a browser): where to put one by hand
    return False, (f"no weights (--tracker-weights FILE, or put {ZOO_NAMES[name][0]} in {cache_path('weights')} or in "
                   f"the folder $TOOLKIT_WEIGHTS names); {MODEL_ZOO}")


TRACKERS.declare("dimp50", "trackers.dimp.tracker:DiMP50Tracker",
                 "DiMP-50 (pytracking dimp50 parameters); needs its checkpoint (pytracking MODEL_ZOO dimp50.pth).",
                 availability=partial(availability, "dimp50"))
TRACKERS.declare("prdimp50", "trackers.dimp.tracker:PrDiMP50Tracker",
                 "PrDiMP-50 (pytracking prdimp50 parameters); needs its checkpoint (pytracking MODEL_ZOO "
                 "prdimp50.pth.tar).",
                 availability=partial(availability, "prdimp50"))
