"""The classifier's filter optimisers: DiMP's Gauss-Newton steepest descent and PrDiMP's Newton steps on the KL loss.

Both follow ``ltr/models/target_classifier/optimizer.py`` (``DiMPSteepestDescentGN``,
``PrDiMPSteepestDescentNewton``) in eval mode, for one sequence: ``feat`` (N, C, H, W), training
boxes (N, 4) ``[x0, y0, w, h]`` in patch pixels, optional memory weights (N,). Constants that are
constructor arguments in the train settings (``ltr/train_settings/dimp/{dimp50,prdimp50}.py``,
``../shared/reference/dimp/README.md``) are named where used.
"""

from __future__ import annotations

import math
from typing import Optional

import torch
import torch.nn.functional as F

from trackers.dimp.network import BIN_DISPLACEMENT, FEAT_STRIDE, NUM_DIST_BINS, apply_feat_transpose, apply_filter

DIMP_MIN_FILTER_REG = 1e-3  # DiMPSteepestDescentGN default min_filter_reg (dimpnet50 does not pass one)
DIMP_ALPHA_EPS = 0.0  # DiMPSteepestDescentGN default alpha_eps
PRDIMP_MIN_FILTER_REG = 0.05  # prdimp50 train settings: optim_min_reg=0.05
PRDIMP_ALPHA_EPS = 0.05  # prdimp50 train settings: alpha_eps=0.05
PRDIMP_GAUSS_SIGMA = 0.9  # prdimp50 train settings: gauss_sigma=output_sigma_factor/search_area_factor*feature_sz


def _centres(boxes: torch.Tensor, filter_size) -> torch.Tensor:
    """Box centres in score cells, (row, col), minus the even-kernel offset (filter_size % 2)/2 (= 0 here)."""
    offset = (torch.tensor(filter_size, dtype=torch.float32, device=boxes.device) % 2) / 2.0
    return ((boxes[:, :2] + boxes[:, 2:] / 2) / FEAT_STRIDE).reshape(-1, 2).flip((1,)) - offset


def distance_map(center: torch.Tensor, output_sz) -> torch.Tensor:
    """(N, 100, H, W) triangular bins of the distance to the centre (``ltr/models/layers/distance.py``)."""
    center = center.view(-1, 2)
    dev = center.device
    bins = torch.arange(NUM_DIST_BINS, dtype=torch.float32, device=dev).view(1, -1, 1, 1)
    k0 = torch.arange(output_sz[0], dtype=torch.float32, device=dev).view(1, 1, -1, 1)
    k1 = torch.arange(output_sz[1], dtype=torch.float32, device=dev).view(1, 1, 1, -1)
    d0 = k0 - center[:, 0].view(-1, 1, 1, 1)
    d1 = k1 - center[:, 1].view(-1, 1, 1, 1)
    diff = torch.sqrt(d0 * d0 + d1 * d1) / BIN_DISPLACEMENT - bins
    return torch.cat((F.relu(1.0 - torch.abs(diff[:, :-1])), (1.0 + diff[:, -1:]).clamp(0, 1)), dim=1)


def _output_size(feat: torch.Tensor, filt: torch.Tensor):
    return feat.shape[-2] + (filt.shape[-2] + 1) % 2, feat.shape[-1] + (filt.shape[-1] + 1) % 2


def dimp_steepest_descent(params, filt: torch.Tensor, feat: torch.Tensor, boxes: torch.Tensor, num_iter: int,
                          sample_weight: Optional[torch.Tensor] = None, iterates: Optional[list] = None) -> torch.Tensor:
    """``num_iter`` GN steepest-descent steps on DiMP's learned loss; returns the new filter (1, C, 4, 4)."""
    num_images = feat.shape[0]
    filter_sz = (filt.shape[-2], filt.shape[-1])
    output_sz = _output_size(feat, filt)
    step_length_factor = torch.exp(params.log_step_length)
    reg_weight = (params.filter_reg * params.filter_reg).clamp(min=DIMP_MIN_FILTER_REG ** 2)
    dist = distance_map(_centres(boxes, filter_sz), output_sz)
    label = params.label_map_predictor(dist).reshape(num_images, 1, *dist.shape[-2:])
    mask = params.target_mask_predictor(dist).reshape(num_images, 1, *dist.shape[-2:])
    spatial_weight = params.spatial_weight_predictor(dist).reshape(num_images, 1, *dist.shape[-2:])
    if sample_weight is None:  # init: every sample 1/N, square-rooted into the residual
        weight = math.sqrt(1.0 / num_images) * spatial_weight
    else:  # updates: sqrt(memory weight)·v
        weight = sample_weight.sqrt().reshape(num_images, 1, 1, 1) * spatial_weight
    for _ in range(num_iter):
        scores = apply_filter(feat, filt)
        # LeakyReluPar and its derivative: (1-m)/2·|s| + (1+m)/2·s
        scores_act = (1.0 - mask) / 2.0 * torch.abs(scores) + (1.0 + mask) / 2.0 * scores
        score_mask = (1.0 - mask) / 2.0 * torch.sign(scores) + (1.0 + mask) / 2.0
        residuals = weight * (scores_act - label)
        residuals_mapped = score_mask * (weight * residuals)
        grad = apply_feat_transpose(feat, residuals_mapped, filter_sz) + reg_weight * filt
        scores_grad = weight * (score_mask * apply_filter(feat, grad))
        alpha_num = (grad * grad).sum(dim=(1, 2, 3))
        alpha_den = ((scores_grad * scores_grad).reshape(num_images, 1, -1).sum(dim=(0, 2))
                     + (reg_weight + DIMP_ALPHA_EPS) * alpha_num).clamp(1e-8)
        alpha = alpha_num / alpha_den
        filt = filt - (step_length_factor * alpha.reshape(-1, 1, 1, 1)) * grad
        if iterates is not None:
            iterates.append(filt)
    return filt


def prdimp_label_density(center: torch.Tensor, output_sz) -> torch.Tensor:
    """(N, 1, H, W) normalised Gaussian label density, σ = 0.9 cells (``get_label_density``, normalize_label=True)."""
    center = center.reshape(center.shape[0], -1, center.shape[-1])
    dev = center.device
    k0 = torch.arange(output_sz[0], dtype=torch.float32, device=dev).reshape(1, 1, -1, 1)
    k1 = torch.arange(output_sz[1], dtype=torch.float32, device=dev).reshape(1, 1, 1, -1)
    dist0 = (k0 - center[:, :, 0].reshape(*center.shape[:2], 1, 1)) ** 2
    dist1 = (k1 - center[:, :, 1].reshape(*center.shape[:2], 1, 1)) ** 2
    sigma = PRDIMP_GAUSS_SIGMA
    g0 = torch.exp(-1.0 / (2 * sigma ** 2) * dist0)
    g1 = torch.exp(-1.0 / (2 * sigma ** 2) * dist1)
    gauss = (g0 / (2 * math.pi * sigma ** 2)) * g1
    gauss = gauss * (gauss > 0.0).float()  # label_threshold 0 (klcedimpnet50 default)
    gauss /= gauss.sum(dim=(-2, -1), keepdim=True) + 1e-8
    return gauss  # label_shrink 0 and no uniform weight (defaults)


def prdimp_steepest_descent(params, filt: torch.Tensor, feat: torch.Tensor, boxes: torch.Tensor, num_iter: int,
                            sample_weight: Optional[torch.Tensor] = None,
                            iterates: Optional[list] = None) -> torch.Tensor:
    """``num_iter`` Newton-approximated steepest-descent steps on the KL/softmax loss (PrDiMP)."""
    num_images = feat.shape[0]
    filter_sz = (filt.shape[-2], filt.shape[-1])
    output_sz = _output_size(feat, filt)
    step_length_factor = torch.exp(params.log_step_length)
    reg_weight = (params.filter_reg * params.filter_reg).clamp(min=PRDIMP_MIN_FILTER_REG ** 2)
    label = prdimp_label_density(_centres(boxes, filter_sz), output_sz)
    if sample_weight is None:
        weight = torch.tensor([1.0 / num_images], device=feat.device)
    else:  # the memory weights themselves (not square-rooted, unlike DiMP)
        weight = sample_weight.reshape(num_images, 1, 1, 1)
    for _ in range(num_iter):
        scores = apply_filter(feat, filt)
        # softmax_reg None: a plain softmax over all cells of each sample
        soft = torch.softmax(scores.reshape(num_images, 1, -1), dim=2).reshape(scores.shape)
        res = weight * (soft - label)
        grad = apply_feat_transpose(feat, res, filter_sz) + reg_weight * filt
        scores_grad = apply_filter(feat, grad)
        sm_scores_grad = soft * scores_grad
        hes_scores_grad = sm_scores_grad - soft * torch.sum(sm_scores_grad, dim=(-2, -1), keepdim=True)
        ghg = (scores_grad * hes_scores_grad).reshape(num_images, 1, -1).sum(dim=2).clamp(min=0)
        ghg = (weight.reshape(weight.shape[0], -1) * ghg).sum(dim=0)
        alpha_num = (grad * grad).sum(dim=(1, 2, 3))
        alpha_den = (ghg + (reg_weight + PRDIMP_ALPHA_EPS) * alpha_num).clamp(1e-8)
        alpha = alpha_num / alpha_den
        filt = filt - (step_length_factor * alpha.reshape(-1, 1, 1, 1)) * grad
        if iterates is not None:
            iterates.append(filt)
    return filt
