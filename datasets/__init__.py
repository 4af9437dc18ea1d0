"""Dataset loaders. This package lists where each built-in dataset declares itself; it imports none.

Each module named in :data:`LOCATIONS` declares its datasets (name and the ``"module:function"`` of
the loader, whose docstring is the line ``toolkit list`` shows) when the registry first looks a
dataset up (:mod:`toolkit.core.registry`); loading reads no data until a loader is called. A new
built-in dataset is a module that declares its loader plus its name here; a user's own dataset uses
``@register_dataset("name")``.
"""

from __future__ import annotations

__all__ = ["Dataset", "LOCATIONS", "Sequence"]

LOCATIONS = ("uavdark", "otb", "folder", "ntvot211", "rendered", "synthdark", "uav123", "uavdt")


def __getattr__(name: str):
    if name in ("Dataset", "Sequence"):  # the base classes, imported on demand like the loaders
        import datasets.base

        return getattr(datasets.base, name)
    raise AttributeError(f"module 'datasets' has no attribute {name!r}")
