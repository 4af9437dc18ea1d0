"""LIME (Guo, Li, Ling, TIP 2017): low-light enhancement by refined illumination-map estimation.

Registered as ``lime``. For a BGR uint8 image S (scaled to [0, 1]):

1. initial illumination T̂(x) = max over R, G, B of S(x);
2. refined illumination T: the minimiser of ‖T − T̂‖² + α Σ_d ‖W_d ∘ ∇_d T‖₁ by the paper's sped-up
   solver (one reweighted quadratic problem, :mod:`enhancers.lime.solver`), weights of strategy
   I, II or III (III, Gaussian window σ = 2, is the paper's choice and the default);
3. T ← max(T, floor)^γ, γ = 0.8 (the paper's gamma on the illumination);
4. R = S / T per channel, clipped to [0, 1], rounded to uint8;
5. optionally (off by default, as in the paper's timing runs) denoising: the luma Y of R is
   denoised and recomposed as R_f = R·T + R_d·(1 − T), so bright regions keep their detail and dark
   ones, where the division amplified noise most, take the denoised value. The paper uses BM3D; it
   is used through ``cv2.xphoto.bm3dDenoising`` when OpenCV was built with it (the pip wheels leave
   it out: it is patented, ``OPENCV_ENABLE_NONFREE``), otherwise ``cv2.fastNlMeansDenoising``
   (non-local means, same 8-bit Y input) stands in, and ``denoiser`` says which ran.

Conventions chosen here (the paper leaves them open): T is clamped below by ``floor`` = 1e-3 before
the gamma so that R stays finite on black pixels; T is not clamped above 1 (the solution of the
system already lies within [min T̂, max T̂], being a weighted average); R is clipped to [0, 1].

What ``toolkit bench lime`` times and checks is public in :mod:`enhancers.lime.measure`.
"""

from __future__ import annotations

from typing import Annotated

import cv2
import numba as nb
import numpy as np

from enhancers.base import Enhancer
from enhancers.lime.solver import SOLVERS, STRATEGIES, refine_illumination
from toolkit.core.errors import ToolkitError
from toolkit.core.params import OneOf, Range, check_parameters


POSITIVE = Range(0, low_open=True)
MAX_PIXELS = 16_000_000


def _bm3d_available() -> bool:
    try:
        cv2.xphoto.bm3dDenoising(np.zeros((8, 8), np.uint8))
        return True
    except (AttributeError, cv2.error):
        return False


@nb.njit(cache=True, parallel=True)
def _max_rgb(bgr):  # T̂ = max over channels / 255, one pass (numpy's max + astype + divide take three)
    out = np.empty(bgr.shape[:2], np.float64)
    for i in nb.prange(bgr.shape[0]):
        for j in range(bgr.shape[1]):
            out[i, j] = max(bgr[i, j, 0], bgr[i, j, 1], bgr[i, j, 2]) / 255.0
    return out


@nb.njit(cache=True, parallel=True)
def _recompose(bgr, t, floor, gamma):  # round(clip(S / max(T, floor)^γ, 0, 1) · 255), the same operations
    out = np.empty_like(bgr)
    for i in nb.prange(bgr.shape[0]):
        for j in range(bgr.shape[1]):
            tg = max(t[i, j], floor) ** gamma
            for c in range(3):
                r = min(max(bgr[i, j, c] / 255.0 / tg, 0.0), 1.0)
                out[i, j, c] = np.uint8(np.rint(r * 255.0))
    return out


class LIME(Enhancer):
    """The illumination-map enhancer of the module's docstring (declared in :mod:`enhancers.lime`).

    Parameters (defaults from the paper where it gives them):
        alpha: weight α of the smoothness term (0.15).
        strategy: weight strategy 1, 2 or 3 (3: Gaussian-windowed, the paper's best).
        sigma: standard deviation of strategy III's Gaussian window (2; window ⌈3σ⌉ either side).
        eps: ε in the weights and the reweighting (1e-3).
        gamma: γ of T^γ (0.8).
        floor: lower clamp of T before the gamma (1e-3; ours).
        solver: "multigrid" (default, fast) or "direct" (sparse LU, the reference).
        denoise: apply the BM3D-style recomposition (False).
        denoise_strength: filter strength h on 8-bit Y (10; ours, for the non-local-means stand-in
            and BM3D alike).
        max_pixels: larger images are refused with a one-line error (16 M, e.g. 4000×4000; 4K UHD
            is 8.3 M): the solver's hierarchy needs ≈ 190 bytes per pixel (measured: 0.74 GB at 2000²),
            so an 8000×8000 frame would take ≈ 12 GB. None: no limit.
    """

    peak_bytes_per_pixel = 200  # measured at full resolution (docs/memory.md)

    learned = False

    # the bounds live in the annotations; the one checker holds the arguments to them (toolkit.core.params)
    def __init__(self, alpha: Annotated[float, POSITIVE] = 0.15, strategy: Annotated[int, OneOf(*STRATEGIES)] = 3,
                 sigma: Annotated[float, POSITIVE] = 2.0, eps: Annotated[float, POSITIVE] = 1e-3,
                 gamma: Annotated[float, Range(0)] = 0.8, floor: Annotated[float, POSITIVE] = 1e-3,
                 solver: Annotated[str, OneOf(*sorted(SOLVERS))] = "multigrid", denoise: bool = False,
                 denoise_strength: Annotated[float, Range(0)] = 10.0,
                 max_pixels: Annotated[int | None, Range(1)] = MAX_PIXELS, device: str = "cpu"):
        check_parameters("enhancer lime", LIME, {k: v for k, v in locals().items() if k not in ("self", "__class__")})
        super().__init__(device)
        self.alpha, self.strategy, self.sigma, self.eps = float(alpha), int(strategy), float(sigma), float(eps)
        self.gamma, self.floor, self.solver = float(gamma), float(floor), solver
        self.denoise, self.denoise_strength = bool(denoise), float(denoise_strength)
        self.max_pixels = max_pixels
        self.denoiser = None
        if self.denoise:
            self.denoiser = "bm3d" if _bm3d_available() else "fastNlMeansDenoising"

    def illumination(self, bgr: np.ndarray) -> np.ndarray:
        """The refined illumination T (before floor and gamma), float64 H×W."""
        height, width = bgr.shape[:2]
        if self.max_pixels and height * width > self.max_pixels:
            raise ToolkitError(f"lime: a {width}×{height} image is over its limit of {self.max_pixels / 1e6:g} M "
                               f"pixels (the solver needs ≈ 190 bytes per pixel); downscale it, or use roi mode")
        t_hat = _max_rgb(np.ascontiguousarray(bgr))
        return refine_illumination(t_hat, self.alpha, self.strategy, self.eps, self.sigma, self.solver)

    def enhance(self, bgr: np.ndarray) -> np.ndarray:
        if not self.denoise:
            return _recompose(np.ascontiguousarray(bgr), self.illumination(bgr), self.floor, self.gamma)
        t = np.maximum(self.illumination(bgr), self.floor) ** self.gamma
        r = np.clip(bgr.astype(np.float64) / 255.0 / t[..., None], 0.0, 1.0)
        if self.denoise:
            r = self._denoise(r, t)
        return np.round(r * 255.0).astype(np.uint8)

    def _denoise(self, r: np.ndarray, t: np.ndarray) -> np.ndarray:
        yuv = cv2.cvtColor(np.round(r * 255.0).astype(np.uint8), cv2.COLOR_BGR2YUV)
        if self.denoiser == "bm3d":
            yuv[..., 0] = cv2.xphoto.bm3dDenoising(yuv[..., 0], h=self.denoise_strength)
        else:
            yuv[..., 0] = cv2.fastNlMeansDenoising(yuv[..., 0], h=self.denoise_strength)
        r_d = cv2.cvtColor(yuv, cv2.COLOR_YUV2BGR).astype(np.float64) / 255.0
        tt = np.clip(t, 0.0, 1.0)[..., None]
        return np.clip(r * tt + r_d * (1.0 - tt), 0.0, 1.0)

    def __repr__(self) -> str:
        return (f"LIME(alpha={self.alpha}, strategy={self.strategy}, gamma={self.gamma}, "
                f"solver={self.solver!r}, denoise={self.denoise})")
