"""Image samples as pytracking cuts them: ``sample_patch`` and the initial augmentations.

Follows ``pytracking/features/preprocessing.py`` and ``pytracking/features/augmentation.py``
(``../shared/reference/dimp/README.md``, "Patch sampling" and "Initialisation"), including the
quirks a faithful copy must keep: truncating ``.long()`` / ``.int()``, the pre-downsampling by
``df = max(int(scale − 0.1), 1)``, a crop of ``szl`` or ``szl + 1`` pixels, replicate padding,
bilinear ``F.interpolate`` without antialiasing, and the patch coordinates ``df·[tl, br]``.

The image is kept as the uint8 H×W×3 RGB array; only the crop is converted to float, which gives
the same pixels as padding the whole float image (the values are integers either way).
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import cv2
import numpy as np
import torch
import torch.nn.functional as F


def _crop_replicate(im: np.ndarray, top: int, bottom: int, left: int, right: int, step: int, off_y: int,
                    off_x: int, device) -> torch.Tensor:
    """F.pad(im2, (-left, right', -top, bottom'), 'replicate') of the subsampled image im2 = im[oy::s, ox::s].

    ``top``/``left`` are the first row/col of the crop in im2 (may be negative), ``bottom``/``right``
    one past the last (may exceed im2); out-of-image rows/cols replicate the border.
    """
    h2 = (im.shape[0] - off_y + step - 1) // step
    w2 = (im.shape[1] - off_x + step - 1) // step
    rows = np.clip(np.arange(top, bottom), 0, h2 - 1) * step + off_y
    cols = np.clip(np.arange(left, right), 0, w2 - 1) * step + off_x
    # gather in uint8 (small), then convert: identical to padding the float image
    crop = im[rows[:, None], cols[None, :]]
    return torch.from_numpy(np.ascontiguousarray(crop)).to(device).permute(2, 0, 1).unsqueeze(0).float()


def sample_patch(im: np.ndarray, pos: torch.Tensor, sample_sz: torch.Tensor, output_sz: Optional[torch.Tensor],
                 mode: str = "replicate", max_scale_change: Optional[float] = None, device="cpu"):
    """(1, 3, out_h, out_w) float 0–255 patch and its (1, 4) coordinates [y0, x0, y1, x1] in the image.

    ``pos`` (y, x) and ``sample_sz`` (h, w) are float32 tensors; ``mode`` is 'replicate' or
    'inside_major' (shrink the crop by min(sample_sz/im_sz) clamped to [1, max_scale_change] and
    shift it inside the image; prdimp50's tracking frames).
    """
    posl = pos.long().clone()
    if mode in ("inside", "inside_major"):
        im_sz = torch.Tensor([im.shape[0], im.shape[1]])
        shrink = sample_sz.float() / im_sz
        shrink = shrink.max() if mode == "inside" else shrink.min()
        shrink.clamp_(min=1, max=max_scale_change)
        sample_sz = (sample_sz.float() / shrink).long()
    if output_sz is not None:
        resize_factor = torch.min(sample_sz.float() / output_sz.float()).item()
        df = int(max(int(resize_factor - 0.1), 1))
    else:
        df = 1
    sz = sample_sz.float() / df
    if df > 1:
        os_ = posl % df
        posl = (posl - os_) / df
        off_y, off_x = int(os_[0].item()), int(os_[1].item())
        h2 = (im.shape[0] - off_y + df - 1) // df
        w2 = (im.shape[1] - off_x + df - 1) // df
    else:
        off_y = off_x = 0
        h2, w2 = im.shape[0], im.shape[1]
    szl = torch.max(sz.round(), torch.Tensor([2])).long()
    tl = posl - (szl - 1) / 2
    br = posl + szl / 2 + 1
    if mode in ("inside", "inside_major"):
        im2_sz = torch.LongTensor([h2, w2])
        shift = (-tl).clamp(0) - (br - im2_sz).clamp(0)
        tl += shift
        br += shift
        outside = ((-tl).clamp(0) + (br - im2_sz).clamp(0)) // 2
        shift = (-tl - outside) * (outside > 0).long()
        tl += shift
        br += shift
    # F.pad's pads are -tl.int() and br.int() - size: truncation toward zero of both corners
    top, left = int(tl[0].int().item()), int(tl[1].int().item())
    bottom, right = int(br[0].int().item()), int(br[1].int().item())
    patch = _crop_replicate(im, top, bottom, left, right, df, off_y, off_x, device)
    coords = df * torch.cat((tl, br)).view(1, 4)
    if output_sz is None or (patch.shape[-2] == output_sz[0] and patch.shape[-1] == output_sz[1]):
        return patch.clone(), coords
    patch = F.interpolate(patch, output_sz.long().tolist(), mode="bilinear")
    return patch, coords


# -- initial augmentations (pytracking/features/augmentation.py) ----------------------------------------------
class Transform:
    """An augmentation: transform the expanded patch, then crop/pad it to the output size with a shift (dy, dx)."""

    kind = "identity"

    def __init__(self, output_sz: Optional[Sequence[int]] = None, shift: Optional[Sequence[int]] = None):
        self.output_sz = output_sz
        self.shift = (0, 0) if shift is None else tuple(shift)

    def crop_to_output(self, image: torch.Tensor) -> torch.Tensor:
        h, w = image.shape[2:]
        pad_h = 0 if self.output_sz is None else (self.output_sz[0] - h) / 2
        pad_w = 0 if self.output_sz is None else (self.output_sz[1] - w) / 2
        pads = (math.floor(pad_w) + self.shift[1], math.ceil(pad_w) - self.shift[1],
                math.floor(pad_h) + self.shift[0], math.ceil(pad_h) - self.shift[0])
        return F.pad(image, pads, "replicate")

    def transform(self, image: torch.Tensor) -> torch.Tensor:
        return image

    def __call__(self, image: torch.Tensor) -> torch.Tensor:
        return self.crop_to_output(self.transform(image))


class Identity(Transform):
    kind = "identity"


class Translation(Transform):
    kind = "translation"

    def __init__(self, translation, output_sz=None, shift=None):
        super().__init__(output_sz, shift)
        self.shift = (self.shift[0] + translation[0], self.shift[1] + translation[1])


class FlipHorizontal(Transform):
    kind = "fliplr"

    def transform(self, image):
        return image.flip((3,))


class Blur(Transform):
    """Separable normalised Gaussian, radius ceil(2σ), zero padding (σ = (σ_y, σ_x))."""

    kind = "blur"

    def __init__(self, sigma, output_sz=None, shift=None):
        super().__init__(output_sz, shift)
        if isinstance(sigma, (float, int)):
            sigma = (sigma, sigma)
        self.sigma = tuple(sigma)
        self.filter_size = [math.ceil(2 * s) for s in self.sigma]
        x = [torch.arange(-k, k + 1, dtype=torch.float32) for k in self.filter_size]
        f = [torch.exp(-(xi ** 2) / (2 * s ** 2)) for xi, s in zip(x, self.sigma)]
        self.filter = [f[0].view(1, 1, -1, 1) / f[0].sum(), f[1].view(1, 1, 1, -1) / f[1].sum()]

    def transform(self, image):
        h, w = image.shape[2:]
        f0, f1 = (f.to(image.device) for f in self.filter)
        im1 = F.conv2d(image.view(-1, 1, h, w), f0, padding=(self.filter_size[0], 0))
        return F.conv2d(im1, f1, padding=(0, self.filter_size[1])).view(1, -1, h, w)


class Rotate(Transform):
    """cv2.warpAffine (bilinear, replicate border) about the patch centre ((H−1)/2, (W−1)/2)."""

    kind = "rotate"

    def __init__(self, angle, output_sz=None, shift=None):
        super().__init__(output_sz, shift)
        self.angle = math.pi * angle / 180

    def transform(self, image):
        arr = np.ascontiguousarray(image.squeeze(0).permute(1, 2, 0).cpu().numpy())
        c = (np.expand_dims(np.array(arr.shape[:2]), 1) - 1) / 2
        r = np.array([[math.cos(self.angle), math.sin(self.angle)],
                      [-math.sin(self.angle), math.cos(self.angle)]])
        matrix = np.concatenate([r, c - r @ c], 1)
        out = cv2.warpAffine(arr, matrix, arr.shape[1::-1], borderMode=cv2.BORDER_REPLICATE)
        return torch.from_numpy(out).float().permute(2, 0, 1).unsqueeze(0).to(image.device)
