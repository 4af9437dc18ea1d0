"""LIME's smoothness weights W_d of strategies I, II, III and the system's coefficients A_d = W_d / (|∇_d T̂| + ε)."""

from __future__ import annotations

import cv2
import numba as nb
import numpy as np

STRATEGIES = (1, 2, 3)


def gaussian_window(sigma: float) -> np.ndarray:
    """Normalised 1-D Gaussian of standard deviation ``sigma``, truncated at ⌈3σ⌉ (window 13 at σ = 2)."""
    radius = max(1, int(np.ceil(3 * sigma)))
    return cv2.getGaussianKernel(2 * radius + 1, sigma, cv2.CV_64F).ravel()


def _window_sum(g: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    # zero padding: Ω(x) only holds positions inside the image, as in the paper's Σ_{y∈Ω(x)}
    return cv2.sepFilter2D(g, cv2.CV_64F, kernel, kernel, borderType=cv2.BORDER_CONSTANT)


@nb.njit(cache=True, parallel=True)
def _window_weights(windowed, ones_r, ones_c, eps, gradient, eps2):
    """ones_r[i]·ones_c[j] / (|windowed| + eps), further divided by (|gradient| + eps2) when a gradient
    is given (one pass instead of numpy's five temporaries; a row per piece on numba's threads)."""
    h, w = windowed.shape
    out = np.empty((h, w))
    for i in nb.prange(h):
        for j in range(w):
            d = abs(windowed[i, j]) + eps
            if gradient.shape[0] > 0:
                d *= abs(gradient[i, j]) + eps2
            out[i, j] = ones_r[i] * ones_c[j] / d
    return out


def _strategy3(gradient: np.ndarray, eps: float, sigma: float, divide_by_gradient: bool) -> np.ndarray:
    kernel = gaussian_window(sigma)
    if gradient.size == 0:
        return np.ones_like(gradient) / (np.abs(gradient) + eps) if divide_by_gradient else np.ones_like(gradient)
    # the window sum of ones is separable: outer product of the 1-D sums
    r = len(kernel) // 2
    ones_r = np.convolve(np.ones(gradient.shape[0]), kernel)[r:r + gradient.shape[0]]
    ones_c = np.convolve(np.ones(gradient.shape[1]), kernel)[r:r + gradient.shape[1]]
    g = np.ascontiguousarray(gradient, dtype=np.float64)
    return _window_weights(_window_sum(g, kernel), ones_r, ones_c, float(eps),
                           g if divide_by_gradient else np.empty((0, 0)), float(eps))


def strategy_weights(gradient: np.ndarray, strategy: int, eps: float, sigma: float) -> np.ndarray:
    """W_d of the paper's three strategies for one direction's gradient ∇_d T̂ (forward differences).

    I: W = 1. II: W = 1 / (|∇_d T̂| + ε). III: W(x) = Σ_{y∈Ω(x)} G_σ(x, y) / (|Σ_{y∈Ω(x)} G_σ(x, y)
    ∇_d T̂(y)| + ε) — the absolute value of the *windowed* gradient (a textured patch whose
    gradients cancel gets a large weight, i.e. is smoothed; a consistent edge keeps a small one).
    The numerator is the Gaussian mass inside the image: 1 in the interior, less near the border.
    """
    if strategy == 1:
        return np.ones_like(gradient)
    if strategy == 2:
        return 1.0 / (np.abs(gradient) + eps)
    if strategy == 3:
        return _strategy3(gradient, eps, sigma, False)
    raise ValueError(f"LIME weight strategy must be 1, 2 or 3, got {strategy!r}")


def smoothness_weights(t_hat: np.ndarray, strategy: int = 3, eps: float = 1e-3,
                       sigma: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """(A_h, A_v) = W_d / (|∇_d T̂| + ε): the coefficients of D_dᵀ diag(A_d) D_d."""
    t_hat = np.asarray(t_hat, dtype=np.float64)
    if strategy not in STRATEGIES:
        raise ValueError(f"LIME weight strategy must be 1, 2 or 3, got {strategy!r}")
    out = []
    for axis in (1, 0):
        g = np.diff(t_hat, axis=axis)
        if strategy == 3:  # fused: W_d and the division by |∇_d T̂| + ε in one pass
            out.append(_strategy3(g, eps, sigma, True))
        else:
            out.append(strategy_weights(g, strategy, eps, sigma) / (np.abs(g) + eps))
    return out[0], out[1]
