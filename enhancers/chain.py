"""Enhancer chains: ``--enhancer zerodce_pp+nlmeans`` applies its stages one after another (the
enhance-then-denoise design of the field's later work) and is one enhancer everywhere a name is
accepted: run folder, digest, gain tables, site.

The registry builds a chain from its name (``ENHANCERS.declare_chain``, below): each
stage is built as if named alone, with the parameters it takes. The chain books each stage's time in
:attr:`EnhancerChain.stage_seconds`, which the runner writes beside the total in ``<seq>_time.txt``.
"""

from __future__ import annotations

import time

import numpy as np

from enhancers.base import Enhancer
from toolkit.core.registry import ENHANCERS


class EnhancerChain(Enhancer):
    """Stages applied in order, each to the one before's output; times kept per stage."""

    def __init__(self, stages: list[Enhancer], names: list[str]):
        super().__init__(getattr(stages[0], "device", "cpu"))
        self.stages = list(stages)
        self.stage_names = list(names)
        self.chain_name = "+".join(names)
        self.learned = any(stage.learned for stage in self.stages)
        #: seconds spent in each stage since the runner last read (and reset) them
        self.stage_seconds = [0.0] * len(self.stages)

    @property
    def name(self) -> str:
        return self.chain_name

    @property
    def num_parameters(self) -> int:
        return sum(stage.num_parameters for stage in self.stages)

    @property
    def changes_pixels(self) -> bool:
        return any(stage.changes_pixels for stage in self.stages)

    @property
    def weights(self):
        """The weights files the stages loaded (none, one path, or a list in stage order)."""
        found = [w for w in (getattr(stage, "weights", None) for stage in self.stages) if w]
        return None if not found else found[0] if len(found) == 1 else found

    def take_stage_seconds(self) -> list[float]:
        """The per-stage seconds since the last call, then zero again."""
        seconds, self.stage_seconds = self.stage_seconds, [0.0] * len(self.stages)
        return seconds

    def _timed(self, k: int, call, value):
        start = time.perf_counter()
        try:
            return call(value)
        finally:
            self.stage_seconds[k] += time.perf_counter() - start

    def enhance(self, bgr: np.ndarray) -> np.ndarray:
        for k, stage in enumerate(self.stages):
            bgr = self._timed(k, stage, bgr)
        return bgr

    def enhance_tensor(self, rgb):
        for k, stage in enumerate(self.stages):
            rgb = self._timed(k, stage.enhance_tensor, rgb)
        return rgb

    def __repr__(self) -> str:
        return f"EnhancerChain({self.chain_name!r})"


# `a+b` is a chain: b applied to a's output, one enhancer everywhere a name is accepted
ENHANCERS.declare_chain("enhancers.chain:EnhancerChain")
