"""Low-light image enhancers; each module registers one with ``@register_enhancer``."""

from enhancers import darklighter, enlightengan, identity, lime, zerodce  # noqa: F401  (registers)
from enhancers.base import Enhancer

__all__ = ["Enhancer"]
