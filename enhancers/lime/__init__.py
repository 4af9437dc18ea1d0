"""LIME (Guo, Li, Ling, TIP 2017): its declaration; the enhancer is :mod:`.enhancer`, the solver of
its illumination map :mod:`.solver`, what its benchmark times and checks :mod:`.measure` and :mod:`.bench`."""

from __future__ import annotations

from toolkit.core.registry import ENHANCERS

ENHANCERS.declare("lime", "enhancers.lime.enhancer:LIME",
                  "LIME (TIP 2017): illumination map = refined max-RGB, image / map^γ; no learned parameters.",
                  extras={"bench": "enhancers.lime.bench:print_bench"})
