"""Tracker parameters of dimp50 and prdimp50, each from its parameter file (or dimp.py's default in code).

Sources: ``pytracking/parameter/dimp/dimp50.py`` and ``pytracking/parameter/dimp/prdimp50.py``
(pytracking 7eb9e74); values read with ``params.get(name, default)`` in
``pytracking/tracker/dimp/dimp.py`` and not set by the parameter file carry "dimp.py default".
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Optional

from toolkit.core.errors import ToolkitError


def _augmentation() -> dict:
    # dimp50.py / prdimp50.py: params.augmentation (identical in both files)
    return {"fliplr": True, "rotate": [10, -10, 45, -45], "blur": [(3, 1), (1, 3), (2, 2)],
            "relativeshift": [(0.6, 0.6), (-0.6, 0.6), (0.6, -0.6), (-0.6, -0.6)], "dropout": (2, 0.2)}


@dataclass(frozen=True)
class DiMPParams:
    """One parameter set; the defaults are dimp50.py's values (prdimp50 overrides in :data:`PRDIMP50`)."""

    image_sample_size: int = 18 * 16  # dimp50.py: params.image_sample_size = 18*16
    search_area_scale: float = 5  # dimp50.py: params.search_area_scale = 5
    border_mode: str = "replicate"  # dimp.py default (dimp50.py sets none)
    patch_max_scale_change: Optional[float] = None  # dimp.py default
    # learning (dimp50.py / prdimp50.py)
    sample_memory_size: int = 50
    learning_rate: float = 0.01
    init_samples_minimum_weight: float = 0.25
    train_skipping: int = 20
    # net optimisation (dimp50.py / prdimp50.py)
    update_classifier: bool = True
    net_opt_iter: int = 10
    net_opt_update_iter: int = 2
    net_opt_hn_iter: int = 1
    # detection (dimp50.py / prdimp50.py: window_output False)
    window_output: bool = False
    score_preprocess: str = "none"  # dimp.py default; prdimp50.py: 'softmax'
    # init augmentation (dimp50.py / prdimp50.py)
    use_augmentation: bool = True
    augmentation: dict = field(default_factory=_augmentation)
    augmentation_expansion_factor: float = 2
    random_shift_factor: float = 1 / 3
    # advanced localisation (dimp50.py / prdimp50.py)
    advanced_localization: bool = True
    target_not_found_threshold: float = 0.25  # dimp50.py 0.25; prdimp50.py 0.04
    distractor_threshold: float = 0.8
    hard_negative_threshold: float = 0.5
    target_neighborhood_scale: float = 2.2
    dispalcement_scale: float = 0.8  # (sic) the parameter files' spelling
    hard_negative_learning_rate: float = 0.02
    update_scale_when_uncertain: bool = True
    uncertain_threshold: float = -float("inf")  # dimp.py default
    hard_sample_threshold: float = -float("inf")  # dimp.py default
    # IoU-Net (dimp50.py / prdimp50.py)
    box_refinement_space: str = "default"  # dimp.py default; prdimp50.py: 'relative'
    iounet_augmentation: bool = False
    iounet_k: int = 3
    num_init_random_boxes: int = 9
    box_jitter_pos: float = 0.1
    box_jitter_sz: float = 0.5
    maximal_aspect_ratio: float = 6
    box_refinement_iter: int = 5  # dimp50.py 5; prdimp50.py 10
    box_refinement_step_length: float = 1  # dimp50.py 1; prdimp50.py 2.5e-3
    box_refinement_step_decay: float = 1
    # dimp.py defaults the parameter files do not set
    scale_factors: tuple = (1.0,)
    target_inside_ratio: float = 0.2
    use_iounet_pos_for_learning: bool = True
    train_sample_interval: int = 1

    def with_overrides(self, overrides: Optional[dict]) -> "DiMPParams":
        if not overrides:
            return self
        known = {f.name for f in fields(self)}
        bad = sorted(set(overrides) - known)
        if bad:
            raise ToolkitError(f"unknown DiMP parameter(s): {', '.join(bad)}")
        return replace(self, **overrides)


DIMP50 = DiMPParams()

PRDIMP50 = DiMPParams(
    image_sample_size=22 * 16,  # prdimp50.py: params.image_sample_size = 22*16
    search_area_scale=6,  # prdimp50.py
    border_mode="inside_major",  # prdimp50.py
    patch_max_scale_change=1.5,  # prdimp50.py
    score_preprocess="softmax",  # prdimp50.py
    target_not_found_threshold=0.04,  # prdimp50.py
    box_refinement_space="relative",  # prdimp50.py
    box_refinement_iter=10,  # prdimp50.py
    box_refinement_step_length=2.5e-3,  # prdimp50.py
)
