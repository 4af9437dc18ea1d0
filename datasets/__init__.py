"""Dataset loaders; each module registers its loaders with ``@register_dataset``."""

from datasets import folder, otb, rendered, synthdark, uav123, uavdark, uavdt  # noqa: F401  (registers)
from datasets.base import Dataset, Sequence

__all__ = ["Dataset", "Sequence"]
