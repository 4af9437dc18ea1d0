"""Single-object trackers; each module registers its trackers with ``@register_tracker``."""

from trackers import dimp, nanotrack, opencv, siamapn, siamrpnpp  # noqa: F401  (registers)
from trackers.base import Tracker

__all__ = ["Tracker"]
