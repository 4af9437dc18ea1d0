"""The DiMP tracking procedure (``pytracking/tracker/dimp/dimp.py``, class ``DiMP``) for dimp50 and prdimp50.

Follows the authors' code step by step (``../shared/reference/dimp/README.md``, "Tracking
procedure"): (y, x) state in float32 tensors, init augmentation of an expanded patch, the filter
initialiser plus ``net_opt_iter`` optimiser steps, per frame one sample at ``target_scale``, the
advanced localisation (not found / hard negative / uncertain), IoU-Net box refinement by gradient
ascent on the boxes, and the sample memory with its weight schedule and periodic / hard-negative
filter updates. Pitfalls kept on purpose: the IoUs returned by the refinement lag the boxes by one
step; the refined scale is not clamped; ``pos_iounet`` of an earlier frame can be reused.

**Randomness.** The authors draw from torch's global CPU generator: 8 × ``rand(2)`` (random shifts
of the flip / blur / rotate augmentations), one ``dropout2d`` channel mask (2, 512) and, in every
frame that is not 'not_found', one ``rand(9, 4)`` for the jittered proposals. Here the same draws
come, in the same order, from a private ``torch.Generator`` seeded with ``seed`` at every
``init`` (the golden calls ``torch.manual_seed(seed)`` right before ``initialize``), so a seed
gives the authors' boxes without touching the process's global generator.

**Enhancer** (``--mode patch``): every image sample the tracker extracts — the 13 initial samples
(identity and augmentations) and each search sample — goes through ``enhancer.enhance_tensor``
(N×3×H×W RGB in [0, 1]) before the network's normalisation.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
import torch

from toolkit.core.errors import ToolkitError
from trackers.base import Box, Tracker
from trackers.dimp import sampling
from trackers.dimp.network import DiMPNet, apply_filter
from trackers.dimp.optim import dimp_steepest_descent, prdimp_steepest_descent
from trackers.dimp.params import DIMP50, PRDIMP50, DiMPParams
from trackers.dimp.weights import load_checkpoint

FLAG_CODES = {"normal": 0, "hard_negative": 1, "uncertain": 2, "not_found": 3}


def rect_to_rel(bb: torch.Tensor, sz_norm: torch.Tensor) -> torch.Tensor:
    """[x, y, w, h] → [cx/sw, cy/sh, log w, log h] (``ltr/data/bounding_box_utils.py``)."""
    c = bb[..., :2] + 0.5 * bb[..., 2:]
    return torch.cat((c / sz_norm, torch.log(bb[..., 2:])), dim=-1)


def rel_to_rect(bb: torch.Tensor, sz_norm: torch.Tensor) -> torch.Tensor:
    sz = torch.exp(bb[..., 2:])
    c = bb[..., :2] * sz_norm
    return torch.cat((c - 0.5 * sz, sz), dim=-1)


def max2d(a: torch.Tensor):
    """Maximum and (row, col) argmax over the last two dimensions (``pytracking/libs/dcf.py``)."""
    max_val_row, argmax_row = torch.max(a, dim=-2)
    max_val, argmax_col = torch.max(max_val_row, dim=-1)
    argmax_row = argmax_row.view(argmax_col.numel(), -1)[torch.arange(argmax_col.numel()), argmax_col.view(-1)]
    argmax_row = argmax_row.reshape(argmax_col.shape)
    return max_val, torch.cat((argmax_row.unsqueeze(-1), argmax_col.unsqueeze(-1)), -1)


class DiMPTracker(Tracker):
    """DiMP / PrDiMP; subclasses set ``variant`` and ``base_params``."""

    supports_patch = True
    variant: str = "dimp50"
    base_params: DiMPParams

    def __init__(self, weights: Optional[str] = None, device: str = "cpu", seed: int = 0,
                 fast_backbone: bool = True, overrides: Optional[dict] = None):
        super().__init__()
        self.params = self.base_params.with_overrides(overrides)
        try:
            self.device = torch.device(device)
        except (RuntimeError, TypeError) as exc:
            raise ToolkitError(f"{self.name}: bad device {device!r}: {exc}") from None
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise ToolkitError(f"{self.name}: device {device!r} asked for, but torch sees no CUDA device")
        self.seed = int(seed)
        net = DiMPNet(self.variant)
        self.weights = load_checkpoint(net, self.name, weights)
        self.net = net.eval().to(self.device)
        for p in self.net.parameters():
            p.requires_grad_(False)
        if fast_backbone:
            from trackers.dimp.fast import fuse_backbone, fuse_iou_features

            self.net.fast_backbone = fuse_backbone(self.net.feature_extractor)
            self.fast_iou_feat = fuse_iou_features(self.net.bb_regressor)
        else:
            self.fast_iou_feat = None
        self.record = False  # True: keep the heavy init tensors in self.init_info (tests)
        self.frame_num = 0
        self.init_info: dict = {}
        self.last: dict = {}
        self.score = float("nan")

    # -- helpers ----------------------------------------------------------------------------------------------
    def _network_input(self, patches: torch.Tensor) -> torch.Tensor:
        """RGB patches 0–255 → the same after the enhancer (in patch mode), on the device."""
        patches = patches.to(self.device)
        if self.enhancer is None or not getattr(self.enhancer, "changes_pixels", True):
            return patches
        with torch.inference_mode():
            out = self.enhancer.enhance_tensor((patches / 255.0).contiguous())
        return out.clamp(0, 1).mul(255.0).to(self.device, torch.float32)

    def _backbone(self, patches: torch.Tensor):
        with torch.no_grad():
            feats = self.net.extract_backbone(self._network_input(patches))
        return feats

    def get_iounet_box(self, pos, sz, sample_pos, sample_scale) -> torch.Tensor:
        """Box [x0, y0, w, h] in the sample's patch coordinates (pixel-index centre convention)."""
        box_center = (pos - sample_pos) / sample_scale + (self.img_sample_sz - 1) / 2
        box_sz = sz / sample_scale
        target_ul = box_center - (box_sz - 1) / 2
        return torch.cat([target_ul.flip((0,)), box_sz.flip((0,))])

    def _rand(self, *shape) -> torch.Tensor:
        return torch.rand(*shape, generator=self.generator)

    def _optimise(self, filt, feat, boxes, num_iter, sample_weight=None, iterates=None):
        fn = dimp_steepest_descent if self.variant == "dimp50" else prdimp_steepest_descent
        with torch.no_grad():
            return fn(self.net.classifier.filter_optimizer, filt, feat, boxes, num_iter, sample_weight, iterates)

    # -- initialisation -----------------------------------------------------------------------------------
    def init(self, frame: np.ndarray, box: Sequence[float]) -> None:
        x, y, w, h = (float(v) for v in box)
        if not (np.isfinite([x, y, w, h]).all() and w > 0 and h > 0):
            raise ToolkitError(f"{self.name}: cannot initialise on box {tuple(box)!r} (needs finite w, h > 0)")
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ToolkitError(f"{self.name}: expected an H×W×3 BGR frame, got shape {frame.shape}")
        p = self.params
        self.generator = torch.Generator().manual_seed(self.seed)
        self.frame_num = 1
        im = np.ascontiguousarray(frame[..., ::-1])  # pytracking reads RGB
        self.pos = torch.Tensor([y + (h - 1) / 2, x + (w - 1) / 2])
        self.target_sz = torch.Tensor([h, w])
        self.image_sz = torch.Tensor([im.shape[0], im.shape[1]])
        sz = p.image_sample_size
        self.img_sample_sz = torch.Tensor([sz, sz])
        self.img_support_sz = self.img_sample_sz
        search_area = torch.prod(self.target_sz * p.search_area_scale).item()
        self.target_scale = math.sqrt(search_area) / self.img_sample_sz.prod().sqrt()
        self.base_target_sz = self.target_sz / self.target_scale
        self.scale_factors = torch.Tensor(list(p.scale_factors))
        self.min_scale_factor = torch.max(10 / self.base_target_sz)
        self.max_scale_factor = torch.min(self.image_sz / self.base_target_sz)
        self.pos_iounet = None

        backbone_feat = self._generate_init_samples(im)
        self._init_classifier(backbone_feat)
        self._init_iou_net(backbone_feat)

    def _generate_init_samples(self, im: np.ndarray):
        p = self.params
        if p.border_mode == "inside":  # only 'inside' shifts the init patch ('inside_major' does not: dimp.py)
            im_sz = torch.Tensor([im.shape[0], im.shape[1]])
            sample_sz = self.target_scale * self.img_sample_sz
            shrink = (sample_sz.float() / im_sz).max()
            shrink.clamp_(min=1, max=p.patch_max_scale_change)
            sample_sz = sample_sz.float() / shrink
            self.init_sample_scale = (sample_sz / self.img_sample_sz).prod().sqrt()
            tl = self.pos - (sample_sz - 1) / 2
            br = self.pos + sample_sz / 2 + 1
            global_shift = - ((-tl).clamp(0) - (br - im_sz).clamp(0)) / self.init_sample_scale
        else:
            self.init_sample_scale = self.target_scale
            global_shift = torch.zeros(2)
        self.init_sample_pos = self.pos.round()  # half to even, as torch.round

        expansion = p.augmentation_expansion_factor
        aug_expansion_sz = self.img_sample_sz.clone()
        aug_output_sz = None
        if expansion is not None and expansion != 1:
            aug_expansion_sz = (self.img_sample_sz * expansion).long()
            aug_expansion_sz += (aug_expansion_sz - self.img_sample_sz.long()) % 2
            aug_expansion_sz = aug_expansion_sz.float()
            aug_output_sz = self.img_sample_sz.long().tolist()

        def rand_shift():
            if p.random_shift_factor > 0:
                return ((self._rand(2) - 0.5) * self.img_sample_sz * p.random_shift_factor
                        + global_shift).long().tolist()
            return None

        gshift = global_shift.long().tolist()
        transforms = [sampling.Identity(aug_output_sz, gshift)]
        augs = p.augmentation if p.use_augmentation else {}
        # the order of dimp.py's generate_init_samples, which fixes the order of the random draws
        if "shift" in augs:
            transforms += [sampling.Translation(s, aug_output_sz, gshift) for s in augs["shift"]]
        if "relativeshift" in augs:
            for s in augs["relativeshift"]:
                absolute = (torch.Tensor(s) * self.img_sample_sz / 2).long().tolist()
                transforms.append(sampling.Translation(absolute, aug_output_sz, gshift))
        if augs.get("fliplr"):
            transforms.append(sampling.FlipHorizontal(aug_output_sz, rand_shift()))
        for sigma in augs.get("blur", ()):
            transforms.append(sampling.Blur(sigma, aug_output_sz, rand_shift()))
        if "scale" in augs:
            raise ToolkitError("the 'scale' augmentation is not used by dimp50/prdimp50 and not implemented")
        for angle in augs.get("rotate", ()):
            transforms.append(sampling.Rotate(angle, aug_output_sz, rand_shift()))
        self.transforms = transforms

        patch, _ = sampling.sample_patch(im, self.init_sample_pos, self.init_sample_scale * aug_expansion_sz,
                                         aug_expansion_sz, device="cpu")
        patches = torch.cat([t(patch) for t in transforms])
        if self.record:
            self.init_info["patches"] = patches
        return self._backbone(patches)

    def _init_classifier(self, backbone_feat) -> None:
        p = self.params
        with torch.no_grad():
            x = self.net.classification_features(backbone_feat["layer3"])
        augs = p.augmentation if p.use_augmentation else {}
        if "dropout" in augs:
            num, prob = augs["dropout"]
            self.transforms.extend(self.transforms[:1] * num)
            # F.dropout2d(x[0:1].expand(num, ...), p, training=True): one Bernoulli keep-mask per channel,
            # drawn from this tracker's generator exactly as dropout2d draws it from the global one
            keep = torch.empty((num, x.shape[1], 1, 1), dtype=x.dtype).bernoulli_(1 - prob, generator=self.generator)
            self.dropout_keep = keep.view(num, -1).clone()
            noise = keep.div_(1 - prob).to(x.device)
            x = torch.cat([x, x[0:1].expand(num, -1, -1, -1) * noise])
        self.feature_sz = torch.Tensor(list(x.shape[-2:]))
        ksz = self.net.classifier.filter_size
        self.kernel_size = torch.Tensor([ksz, ksz])
        self.output_sz = self.feature_sz + (self.kernel_size + 1) % 2

        self.classifier_target_box = self.get_iounet_box(self.pos, self.target_sz, self.init_sample_pos,
                                                         self.init_sample_scale)
        boxes = torch.stack([self.classifier_target_box + torch.Tensor([t.shift[1], t.shift[0], 0, 0])
                             for t in self.transforms]).to(self.device)
        self.target_boxes = boxes.new_zeros(p.sample_memory_size, 4)
        self.target_boxes[:boxes.shape[0], :] = boxes

        with torch.no_grad():
            init_filter = self.net.classifier.filter_initializer(x, boxes)
        iterates = [init_filter] if self.record else None
        self.target_filter = self._optimise(init_filter, x, boxes, p.net_opt_iter, None, iterates)
        if self.record:
            self.init_info.update(clf_feat=x, target_boxes=boxes, filter_init=init_filter,
                                  filter_iterates=torch.cat(iterates), backbone=backbone_feat)
        # memory (init_memory)
        self.num_init_samples = x.shape[0]
        self.num_stored_samples = self.num_init_samples
        self.previous_replace_ind = None
        self.sample_weights = x.new_zeros(p.sample_memory_size)
        self.sample_weights[:self.num_init_samples] = x.new_ones(1) / x.shape[0]
        self.training_samples = x.new_zeros(p.sample_memory_size, *x.shape[1:])
        self.training_samples[:x.shape[0]] = x

    def _init_iou_net(self, backbone_feat) -> None:
        p = self.params
        if p.iounet_augmentation:
            raise ToolkitError("iounet_augmentation is False in dimp50.py / prdimp50.py; True is not implemented")
        t0 = self.transforms[0]
        box = (self.classifier_target_box + torch.Tensor([t0.shift[1], t0.shift[0], 0, 0])).view(1, 4).to(self.device)
        with torch.no_grad():
            m3, m4 = self.net.bb_regressor.get_modulation(backbone_feat["layer2"][:1], backbone_feat["layer3"][:1], box)
        self.iou_modulation = (m3.mean(0), m4.mean(0))

    # -- tracking -----------------------------------------------------------------------------------------
    def track(self, frame: np.ndarray) -> Box:
        if self.frame_num == 0:
            raise ToolkitError(f"{self.name}: track() called before init()")
        p = self.params
        self.frame_num += 1
        im = np.ascontiguousarray(frame[..., ::-1])
        last: dict = {"frame_num": self.frame_num}
        self.last = last

        centred = self.pos + ((self.feature_sz + self.kernel_size) % 2) * self.target_scale * \
            self.img_support_sz / (2 * self.feature_sz)
        patches, coords = [], []
        for s in self.target_scale * self.scale_factors:
            patch, coord = sampling.sample_patch(im, centred, s * self.img_sample_sz, self.img_sample_sz,
                                                 mode=p.border_mode, max_scale_change=p.patch_max_scale_change)
            patches.append(patch)
            coords.append(coord)
        patches, coords = torch.cat(patches), torch.cat(coords)
        backbone_feat = self._backbone(patches)
        with torch.no_grad():
            test_x = self.net.classification_features(backbone_feat["layer3"])
        coords = coords.float()
        sample_pos = 0.5 * (coords[:, :2] + coords[:, 2:] - 1)
        sample_scales = ((coords[:, 2:] - coords[:, :2]) / self.img_sample_sz).prod(dim=1).sqrt()
        with torch.no_grad():
            scores_raw = apply_filter(test_x, self.target_filter)
        translation_vec, scale_ind, s, flag = self._localize(scores_raw, sample_pos, sample_scales)
        new_pos = sample_pos[scale_ind, :] + translation_vec
        last.update(patches=patches, backbone=backbone_feat, scores_raw=scores_raw, score_map=s[scale_ind],
                    flag=flag, sample_pos=sample_pos[scale_ind], sample_scale=sample_scales[scale_ind],
                    translation_vec=translation_vec)

        if flag != "not_found":
            update_scale = p.update_scale_when_uncertain or flag != "uncertain"
            self._update_state(new_pos)
            self._refine_target_box(backbone_feat, sample_pos[scale_ind, :], sample_scales[scale_ind], scale_ind,
                                    update_scale)

        update_flag = flag not in ("not_found", "uncertain")
        hard_negative = flag == "hard_negative"
        learning_rate = p.hard_negative_learning_rate if hard_negative else None
        last["classifier_update"] = (False, False)
        if update_flag and p.update_classifier:
            train_x = test_x[scale_ind:scale_ind + 1, ...]
            target_box = self.get_iounet_box(self.pos, self.target_sz, sample_pos[scale_ind, :],
                                             sample_scales[scale_ind])
            last["update_target_box"] = target_box
            ran = self._update_classifier(train_x, target_box, learning_rate)
            last["classifier_update"] = (True, ran)

        if flag != "not_found" and self.pos_iounet is not None:
            self.pos = self.pos_iounet.clone()
        score_map = s[scale_ind, ...]
        self.score = float(torch.max(score_map).item())
        last["max_score"] = self.score
        state = torch.cat((self.pos[[1, 0]] - (self.target_sz[[1, 0]] - 1) / 2, self.target_sz[[1, 0]]))
        return tuple(float(v) for v in state.tolist())

    def _localize(self, scores_raw: torch.Tensor, sample_pos, sample_scales):
        """Advanced localisation (as ATOM): flag 'normal' / 'hard_negative' / 'uncertain' / 'not_found'."""
        p = self.params
        scores = scores_raw.squeeze(1).cpu()
        if p.score_preprocess == "softmax":  # softmax_reg None: a plain softmax over the map
            scores = torch.softmax(scores.view(scores.shape[0], -1), dim=-1).view(scores.shape)
        elif p.score_preprocess == "exp":
            scores = scores.exp()
        elif p.score_preprocess != "none":
            raise ToolkitError(f"unknown score_preprocess {p.score_preprocess!r}")
        if not p.advanced_localization or p.window_output:
            raise ToolkitError("dimp50/prdimp50 use advanced_localization without an output window; "
                               "other settings are not implemented")
        sz = scores.shape[-2:]
        score_sz = torch.Tensor(list(sz))
        output_sz = score_sz - (self.kernel_size + 1) % 2
        score_center = (score_sz - 1) / 2

        max_score1, max_disp1 = max2d(scores)
        _, scale_ind = torch.max(max_score1, dim=0)
        sample_scale = sample_scales[scale_ind]
        max_score1 = max_score1[scale_ind]
        max_disp1 = max_disp1[scale_ind, ...].float().cpu().view(-1)
        target_disp1 = max_disp1 - score_center
        translation_vec1 = target_disp1 * (self.img_support_sz / output_sz) * sample_scale
        self.last["max_score1"] = float(max_score1.item())

        if max_score1.item() < p.target_not_found_threshold:
            return translation_vec1, scale_ind, scores, "not_found"
        if max_score1.item() < p.uncertain_threshold:
            return translation_vec1, scale_ind, scores, "uncertain"
        if max_score1.item() < p.hard_sample_threshold:
            return translation_vec1, scale_ind, scores, "hard_negative"

        neigh = p.target_neighborhood_scale * (self.target_sz / sample_scale) * (output_sz / self.img_support_sz)
        top = max(round(max_disp1[0].item() - neigh[0].item() / 2), 0)
        bottom = min(round(max_disp1[0].item() + neigh[0].item() / 2 + 1), sz[0])
        left = max(round(max_disp1[1].item() - neigh[1].item() / 2), 0)
        right = min(round(max_disp1[1].item() + neigh[1].item() / 2 + 1), sz[1])
        masked = scores[scale_ind:scale_ind + 1, ...].clone()
        masked[..., top:bottom, left:right] = 0

        max_score2, max_disp2 = max2d(masked)
        max_disp2 = max_disp2.float().cpu().view(-1)
        target_disp2 = max_disp2 - score_center
        translation_vec2 = target_disp2 * (self.img_support_sz / output_sz) * sample_scale
        prev_target_vec = (self.pos - sample_pos[scale_ind, :]) / ((self.img_support_sz / output_sz) * sample_scale)

        if max_score2 > p.distractor_threshold * max_score1:
            disp_norm1 = torch.sqrt(torch.sum((target_disp1 - prev_target_vec) ** 2))
            disp_norm2 = torch.sqrt(torch.sum((target_disp2 - prev_target_vec) ** 2))
            disp_threshold = p.dispalcement_scale * math.sqrt(sz[0] * sz[1]) / 2
            if disp_norm2 > disp_threshold and disp_norm1 < disp_threshold:
                return translation_vec1, scale_ind, scores, "hard_negative"
            if disp_norm2 < disp_threshold and disp_norm1 > disp_threshold:
                return translation_vec2, scale_ind, scores, "hard_negative"
            return translation_vec1, scale_ind, scores, "uncertain"
        if max_score2 > p.hard_negative_threshold * max_score1 and max_score2 > p.target_not_found_threshold:
            return translation_vec1, scale_ind, scores, "hard_negative"
        return translation_vec1, scale_ind, scores, "normal"

    def _update_state(self, new_pos: torch.Tensor) -> None:
        inside_offset = (self.params.target_inside_ratio - 0.5) * self.target_sz
        self.pos = torch.max(torch.min(new_pos, self.image_sz - inside_offset), inside_offset)

    # -- IoU-Net refinement -------------------------------------------------------------------------------
    def _refine_target_box(self, backbone_feat, sample_pos, sample_scale, scale_ind, update_scale: bool) -> None:
        p = self.params
        init_box = self.get_iounet_box(self.pos, self.target_sz, sample_pos, sample_scale)
        with torch.no_grad():
            iou_feat_fn = self.fast_iou_feat if self.fast_iou_feat is not None else self.net.bb_regressor.get_iou_feat
            c3, c4 = iou_feat_fn(backbone_feat["layer2"], backbone_feat["layer3"])
            iou_feat = self.net.bb_regressor.modulate(self.iou_modulation,
                                                      (c3[scale_ind:scale_ind + 1], c4[scale_ind:scale_ind + 1]))
        init_boxes = init_box.view(1, 4).clone()
        rand = None
        if p.num_init_random_boxes > 0:
            square_box_sz = init_box[2:].prod().sqrt()
            rand_factor = square_box_sz * torch.cat([p.box_jitter_pos * torch.ones(2), p.box_jitter_sz * torch.ones(2)])
            minimal_edge_size = init_box[2:].min() / 3
            rand = self._rand(p.num_init_random_boxes, 4)
            rand_bb = (rand - 0.5) * rand_factor
            new_sz = (init_box[2:] + rand_bb[:, 2:]).clamp(minimal_edge_size)
            new_center = (init_box[:2] + init_box[2:] / 2) + rand_bb[:, :2]
            init_boxes = torch.cat([init_box.view(1, 4), torch.cat([new_center - new_sz / 2, new_sz], 1)])
        trace_boxes, trace_ious = [], []
        if p.box_refinement_space == "default":
            output_boxes, output_iou = self._optimize_boxes_default(iou_feat, init_boxes, trace_boxes, trace_ious)
        elif p.box_refinement_space == "relative":
            output_boxes, output_iou = self._optimize_boxes_relative(iou_feat, init_boxes, trace_boxes, trace_ious)
        else:
            raise ToolkitError(f"unknown box_refinement_space {p.box_refinement_space!r}")
        self.last.update(iou_init_boxes=init_boxes, rng_box_jitter=rand, iou_trace_boxes=torch.stack(trace_boxes),
                         iou_trace_ious=torch.stack(trace_ious), iou_output_boxes=output_boxes.clone(),
                         iou_output_ious=output_iou.clone())

        output_boxes[:, 2:].clamp_(1)
        aspect_ratio = output_boxes[:, 2] / output_boxes[:, 3]
        keep = (aspect_ratio < p.maximal_aspect_ratio) * (aspect_ratio > 1 / p.maximal_aspect_ratio)
        output_boxes, output_iou = output_boxes[keep, :], output_iou[keep]
        if output_boxes.shape[0] == 0:
            return
        topk = min(p.iounet_k, output_boxes.shape[0])
        _, inds = torch.topk(output_iou, topk)
        predicted_box = output_boxes[inds, :].mean(0)
        new_pos = predicted_box[:2] + predicted_box[2:] / 2
        new_pos = (new_pos.flip((0,)) - (self.img_sample_sz - 1) / 2) * sample_scale + sample_pos
        new_target_sz = predicted_box[2:].flip((0,)) * sample_scale
        new_scale = torch.sqrt(new_target_sz.prod() / self.base_target_sz.prod())
        self.pos_iounet = new_pos.clone()
        if p.use_iounet_pos_for_learning:
            self.pos = new_pos.clone()
        self.target_sz = new_target_sz
        if update_scale:
            self.target_scale = new_scale

    def _predict_iou(self, attended, boxes: torch.Tensor) -> torch.Tensor:
        return self.net.bb_regressor.predict_iou_modulated(attended, boxes.to(self.device).view(-1, 4))

    def _optimize_boxes_default(self, iou_feat, init_boxes, trace_boxes, trace_ious):
        p = self.params
        output_boxes = init_boxes.view(1, -1, 4).to(self.device)
        step_length = p.box_refinement_step_length
        outputs = None
        for _ in range(p.box_refinement_iter):
            bb_init = output_boxes.clone().detach()
            bb_init.requires_grad = True
            with torch.enable_grad():
                outputs = self._predict_iou(iou_feat, bb_init)
                outputs.backward(gradient=torch.ones_like(outputs))
            trace_boxes.append(bb_init.detach().view(-1, 4).cpu())
            trace_ious.append(outputs.detach().view(-1).cpu())
            output_boxes = bb_init + step_length * bb_init.grad * bb_init[:, :, 2:].repeat(1, 1, 2)
            output_boxes = output_boxes.detach()
            step_length *= p.box_refinement_step_decay
        return output_boxes.view(-1, 4).cpu(), outputs.detach().view(-1).cpu()

    def _optimize_boxes_relative(self, iou_feat, init_boxes, trace_boxes, trace_ious):
        p = self.params
        output_boxes = init_boxes.view(1, -1, 4).to(self.device)
        step_length = p.box_refinement_step_length
        sz_norm = output_boxes[:, :1, 2:].clone()
        output_boxes_rel = rect_to_rel(output_boxes, sz_norm)
        outputs = None
        for _ in range(p.box_refinement_iter):
            bb_init_rel = output_boxes_rel.clone().detach()
            bb_init_rel.requires_grad = True
            with torch.enable_grad():
                bb_init = rel_to_rect(bb_init_rel, sz_norm)
                outputs = self._predict_iou(iou_feat, bb_init)
                outputs.backward(gradient=torch.ones_like(outputs))
            trace_boxes.append(bb_init.detach().view(-1, 4).cpu())
            trace_ious.append(outputs.detach().view(-1).cpu())
            output_boxes_rel = (bb_init_rel + step_length * bb_init_rel.grad).detach()
            step_length *= p.box_refinement_step_decay
        output_boxes = rel_to_rect(output_boxes_rel, sz_norm)
        return output_boxes.view(-1, 4).cpu(), outputs.detach().view(-1).cpu()

    # -- memory and filter updates ------------------------------------------------------------------------
    def _update_sample_weights(self, learning_rate: float) -> int:
        p = self.params
        sw = self.sample_weights
        lr = learning_rate
        init_weight = p.init_samples_minimum_weight or None
        num_init = self.num_init_samples
        s_ind = 0 if init_weight is None else num_init
        num_samp = self.num_stored_samples
        prev = self.previous_replace_ind
        if num_samp == 0 or lr == 1:
            sw[:] = 0
            sw[0] = 1
            r_ind = 0
        else:
            if num_samp < sw.shape[0]:
                r_ind = num_samp
            else:
                _, r = torch.min(sw[s_ind:], 0)
                r_ind = int(r.item()) + s_ind
            if prev is None:
                sw /= 1 - lr
                sw[r_ind] = lr
            else:
                sw[r_ind] = sw[prev] / (1 - lr)
        sw /= sw.sum()
        if init_weight is not None and sw[:num_init].sum() < init_weight:
            sw /= init_weight + sw[num_init:].sum()
            sw[:num_init] = init_weight / num_init
        return r_ind

    def _update_classifier(self, train_x, target_box, learning_rate=None) -> bool:
        p = self.params
        hard_negative = learning_rate is not None
        if learning_rate is None:
            learning_rate = p.learning_rate
        if hard_negative or self.frame_num % p.train_sample_interval == 0:
            r_ind = self._update_sample_weights(learning_rate)
            self.previous_replace_ind = r_ind
            self.training_samples[r_ind:r_ind + 1, ...] = train_x
            self.target_boxes[r_ind, :] = target_box.to(self.target_boxes.device)
            self.num_stored_samples += 1
        num_iter = 0
        if hard_negative:
            num_iter = p.net_opt_hn_iter
        elif (self.frame_num - 1) % p.train_skipping == 0:
            num_iter = p.net_opt_update_iter
        if num_iter > 0:
            n = self.num_stored_samples
            self.target_filter = self._optimise(self.target_filter, self.training_samples[:n, ...],
                                                self.target_boxes[:n, :].clone(), num_iter,
                                                self.sample_weights[:n])
        return num_iter > 0


class DiMP50Tracker(DiMPTracker):
    """dimp50: ``pytracking/parameter/dimp/dimp50.py`` with ``dimpnet50``."""

    variant = "dimp50"
    base_params = DIMP50


class PrDiMP50Tracker(DiMPTracker):
    """prdimp50: ``pytracking/parameter/dimp/prdimp50.py`` with ``klcedimpnet50``."""

    variant = "prdimp50"
    base_params = PRDIMP50
