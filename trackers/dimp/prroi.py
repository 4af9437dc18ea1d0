"""Precise RoI pooling (Jiang et al., ECCV 2018): the exact integral of the bilinear interpolant over each bin.

The authors' PrRoIPool2D is CUDA-only; this is the same operator in vectorised torch
(``../shared/reference/dimp/README.md``, "PrRoIPool"). A roi ``(batch, x1, y1, x2, y2)`` in input
pixels is multiplied by ``spatial_scale``; bin (ph, pw) covers ``[x1 + pw·bw, x1 + (pw+1)·bw] ×
[y1 + ph·bh, …]`` with ``bw = max(x2 − x1, 0)/PW``; the output is ``∬_bin f / (bw·bh)`` (0 for an
empty bin), where ``f`` is the bilinear interpolant of the samples at integer coordinates, taken
as 0 outside the map (so it falls linearly to 0 between index −1 and 0 and between H−1 and H).

The bilinear interpolant is separable, ``f(y, x) = Σ_hw F[h, w]·Λ(y − h)·Λ(x − w)`` with the hat
``Λ(u) = max(0, 1 − |u|)``, so ``∬_bin f = Σ_hw F[h, w]·Ay(h)·Ax(w)`` with
``Ax(w) = G(x_end − w) − G(x_start − w)`` and ``G`` the antiderivative of the hat. Everything is
evaluated in float64 (the cancellation in ``G(b) − G(a)`` for tiny bins costs float32 ~1e-5) and
returned in the input dtype. Autograd differentiates it w.r.t. the features *and* the roi
coordinates; that derivative is exactly the CUDA ``PrRoIPoolingCoorBackward`` (edge line integrals
minus edge length × output, over the area), which the IoU-Net box refinement climbs.
"""

from __future__ import annotations

import math

import torch


def hat_antiderivative(u: torch.Tensor) -> torch.Tensor:
    """G(u) = ∫_{-inf}^{u} max(0, 1 − |t|) dt: 0 below −1, 1 above 1, two parabolas between."""
    u = u.clamp(-1.0, 1.0)
    return torch.where(u < 0, 0.5 * (u + 1.0) ** 2, 1.0 - 0.5 * (1.0 - u) ** 2)


def _bin_weights(start: torch.Tensor, size: torch.Tensor, bins: int, length: int, first: int = 0) -> torch.Tensor:
    """(R, bins, length): ∫ over bin b of the hat centred on sample k = first … first+length−1 (float64)."""
    b = torch.arange(bins, dtype=torch.float64, device=start.device)
    lo = start[:, None] + b[None, :] * size[:, None]  # (R, bins)
    hi = start[:, None] + (b[None, :] + 1.0) * size[:, None]
    k = torch.arange(first, first + length, dtype=torch.float64, device=start.device)
    return hat_antiderivative(hi[:, :, None] - k) - hat_antiderivative(lo[:, :, None] - k)


def _reach(lo: torch.Tensor, hi: torch.Tensor, length: int) -> tuple[int, int]:
    """[first, last+1) of the samples within distance < 1 of some [lo, hi] (with one spare on each side)."""
    lo, hi = lo.detach(), hi.detach()
    a = math.floor(float(torch.minimum(lo, hi).min())) - 1
    b = math.ceil(float(torch.maximum(lo, hi).max())) + 2
    a, b = min(max(a, 0), length), min(max(b, 0), length)
    return (a, b) if b > a else (0, 1)  # nothing reachable: one sample, whose weight is 0


def prroi_pool2d(features: torch.Tensor, rois: torch.Tensor, pooled_height: int, pooled_width: int,
                 spatial_scale: float, out_dtype: torch.dtype | None = None) -> torch.Tensor:
    """(N, C, H, W) features, (R, 5) rois [batch, x1, y1, x2, y2] → (R, C, PH, PW) pooled features.

    The output has ``out_dtype``, default the features' dtype (pass float64 features with
    ``out_dtype=torch.float32`` to reuse one float64 copy over several calls).
    """
    dtype = features.dtype if out_dtype is None else out_dtype
    if rois.numel() == 0:
        return features.new_zeros(0, features.shape[1], pooled_height, pooled_width, dtype=dtype)
    feats = features.to(torch.float64)
    r = rois.to(torch.float64)
    batch = r[:, 0].detach().long()
    x1, y1 = r[:, 1] * spatial_scale, r[:, 2] * spatial_scale
    x2, y2 = r[:, 3] * spatial_scale, r[:, 4] * spatial_scale
    bin_w = (x2 - x1).clamp(min=0.0) / pooled_width
    bin_h = (y2 - y1).clamp(min=0.0) / pooled_height
    # samples farther than 1 from every roi have weight exactly 0 (and so does their derivative):
    # integrate over the rows/columns the rois can reach only (the IoU-Net's proposals cover a small window)
    (r0, r1), (c0, c1) = (_reach(y1, y1 + bin_h * pooled_height, feats.shape[2]),
                          _reach(x1, x1 + bin_w * pooled_width, feats.shape[3]))
    ax = _bin_weights(x1, bin_w, pooled_width, c1 - c0, c0)  # (R, PW, W')
    ay = _bin_weights(y1, bin_h, pooled_height, r1 - r0, r0)  # (R, PH, H')
    if bool((batch == batch[0]).all()):  # one image (the tracker's case): no per-roi gather of the map
        integral = torch.einsum("rph,chw,rqw->rcpq", ay, feats[int(batch[0]), :, r0:r1, c0:c1], ax)
    else:
        integral = torch.einsum("rph,rchw,rqw->rcpq", ay, feats[batch][:, :, r0:r1, c0:c1], ax)
    area = bin_w * bin_h
    nonempty = area > 0
    # an empty bin outputs 0 and passes no gradient (as the CUDA kernel); a safe divisor keeps autograd finite
    safe = torch.where(nonempty, area, torch.ones_like(area))
    out = torch.where(nonempty[:, None, None, None], integral / safe[:, None, None, None],
                      torch.zeros_like(integral))
    return out.to(dtype)
