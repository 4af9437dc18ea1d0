"""Dataset loaders; each module registers its loaders with ``@register_dataset``."""

from datasets import rendered, uavdark  # noqa: F401  (registers)
from datasets.base import Dataset, Sequence

__all__ = ["Dataset", "Sequence"]
