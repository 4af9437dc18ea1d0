"""SiamAPN (Fu et al., ICRA 2021) as the authors track: APN anchors, three fused scores, pysot post-processing.

Hyper-parameters from vision4robotics/SiamAPN ``experiments/config.yaml`` over ``config_apn.py``
(``../shared/reference/siamapn/README.md``): exemplar 127, instance 287, stride 8 (ANCHOR.STRIDE),
21×21 positions, one anchor each; penalty_k 0.08, window influence 0.4364 (``config_apn.py``
default: the yaml does not set it), lr 0.302, score weights w1/w2/w3 = 1.18/1.0/1.0. The third score
is ``cls3``'s **raw logit** (no sigmoid), so the fused score can leave [0, 1]. The penalty adds 1e-5
to its ratio denominators (unlike pysot). Anchors are rebuilt every frame from the APN output ×143
(TRAIN.SEARCH_SIZE // 2) on the grid 8c + 63 − 143 (TRAIN.MOV 63).
"""

from __future__ import annotations


import numpy as np

from toolkit.core.registry import TRACKERS
from trackers.siamese import SiameseConfig, TorchSiameseTracker, decode_anchor_deltas, hanning_window, \
    softmax_foreground

CONFIG = SiameseConfig(exemplar_size=127, instance_size=287, penalty_k=0.08, window_influence=0.4364, lr=0.302,
                       ratio_eps=1e-5)
W1, W2, W3 = 1.18, 1.0, 1.0
STRIDE, OUTPUT_SIZE, MOV, SEARCH_HALF = 8, 21, 63, 287 // 2
SCORE_SIZE = (CONFIG.instance_size - CONFIG.exemplar_size) // STRIDE + 1
OFFICIAL = ("the authors publish general_model.pth via https://github.com/vision4robotics/SiamAPN "
            "(download links in its README)")


def apn_anchors(ranchors: np.ndarray) -> np.ndarray:
    """The authors' ``generate_anchor``: (4, S, S) APN map (left, right, top, bottom)/143 → (S², 4) float64.

    As in their code, the extents stay float32 (torch ×143) and the grid is float64.
    """
    extents = (ranchors * np.float32(SEARCH_HALF)).reshape(4, -1).astype(np.float32)
    grid = STRIDE * np.linspace(0, OUTPUT_SIZE - 1, OUTPUT_SIZE) + MOV - SEARCH_HALF
    gx, gy = np.tile(grid, OUTPUT_SIZE), np.repeat(grid, OUTPUT_SIZE)  # index 21·row + col
    left, right, top, bottom = extents
    w, h = left + right, top + bottom
    anchors = np.zeros((OUTPUT_SIZE * OUTPUT_SIZE, 4))
    anchors[:, 0], anchors[:, 1] = gx - left + w / 2, gy - top + h / 2
    anchors[:, 2], anchors[:, 3] = w, h
    return anchors


class SiamAPN(TorchSiameseTracker):
    """SiamAPN (authors' architecture and tracking); needs --tracker-weights (authors' general_model.pth)."""

    config = CONFIG
    official = OFFICIAL

    def build_model(self):
        from trackers.models.siamapn import SiamAPNModel

        return SiamAPNModel()

    def make_window(self) -> np.ndarray:
        return hanning_window(SCORE_SIZE)

    def set_template(self, z: np.ndarray) -> None:
        self.model.template(self.torch.from_numpy(z).to(self.device))

    def predict(self, x: np.ndarray):
        out = self.model.track(self.torch.from_numpy(x).to(self.device))
        raw = {k: out[k][0].cpu().numpy() for k in ("cls1", "cls2", "cls3", "loc", "ranchors")}
        self.last_outputs = raw
        anchors = apn_anchors(raw["ranchors"])
        score = (softmax_foreground(raw["cls1"].reshape(2, -1)) * W1
                 + softmax_foreground(raw["cls2"].reshape(2, -1)) * W2
                 + raw["cls3"].reshape(-1) * W3) / 3
        self.last_outputs["anchors"] = anchors
        return score, decode_anchor_deltas(raw["loc"], anchors)


TRACKERS.declare("siamapn", f"{__name__}:SiamAPN", availability=SiamAPN.availability)  # described by its docstring
