"""Low-light enhancers. This package lists where each built-in enhancer declares itself; it imports none.

Each module or package named in :data:`LOCATIONS` declares its enhancer, without importing torch:
its name, the ``"module:attribute"`` of its class, the line ``toolkit list`` shows, its **tags** (the
named weights it can load: ``--enhancer darklighter.synthdark_s350`` is DarkLighter with our
weights, a bare ``darklighter`` its default tag, the authors'), the map size it shows, and its
``extras``: what other commands do with it (``"train"``, its training recipe module; ``"export"``,
that ``toolkit export`` takes it; ``"bench"``, its entry in ``toolkit bench enhancers``). The
registry imports these declarations on its first lookup and the class when the enhancer is first
built (:mod:`toolkit.core.registry`). So a new built-in enhancer is a package that declares itself
plus its name here; a user's own enhancer uses ``@register_enhancer("name", tags={...})``.
"""

from __future__ import annotations

__all__ = ["Enhancer", "LOCATIONS"]

# The order of `toolkit bench enhancers`: DarkLighter's lines open with the machine (torch, CPUs,
# load), LIME's one line sits beside the learned ones, LDEnhancer's plain module takes seconds per
# 960×540 frame, and EnlightenGAN's comes last because its 1280×720 frame alone takes tens of seconds.
LOCATIONS = ("identity", "darklighter", "zerodce", "highlightnet", "zerodce_pp", "lime", "sct", "ldenhancer",
             "enlightengan", "nlmeans", "chain")


def __getattr__(name: str):
    if name == "Enhancer":  # the base class, imported on demand like the plug-ins
        from enhancers.base import Enhancer

        return Enhancer
    raise AttributeError(f"module 'enhancers' has no attribute {name!r}")
