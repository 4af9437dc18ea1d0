"""Single-object trackers. This package lists where each built-in tracker declares itself; it imports none.

Each module or package named in :data:`LOCATIONS` declares its trackers (name, the
``"module:attribute"`` of the class, what ``toolkit list`` shows, its tags such as
``nanotrack.opencv``, an availability check that only looks at files) without importing torch; the
registry imports the declarations on its first lookup and a tracker's module when it is first built
(:mod:`toolkit.core.registry`). A new built-in tracker is a module that declares itself plus its name
here; a user's own tracker uses ``@register_tracker("name")``.
"""

from __future__ import annotations

__all__ = ["LOCATIONS", "Tracker"]

LOCATIONS = ("opencv", "nanotrack", "siamapn", "siamrpnpp", "dimp")


def __getattr__(name: str):
    if name == "Tracker":  # the base class, imported on demand like the plug-ins
        from trackers.base import Tracker

        return Tracker
    raise AttributeError(f"module 'trackers' has no attribute {name!r}")
