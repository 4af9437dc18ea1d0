"""The project's night camera model: turns a normal-light frame into the frame a UAV camera records at night.

Steps, in this order (all in linear light, BGR):

1. sRGB decode of the day frame, taken as the scene's reflectance under daylight;
2. illumination: ``exposure`` × ``ambient_colour`` (weak, colour-cast sky/ambient light) plus
   street-lamp pools (``lamp_map`` × ``lamp_strength`` × ``lamp_colour``, sodium-vapour orange);
3. sensor noise, Poissonian-Gaussian (Foi et al. 2008): variance ``shot_noise`` × signal +
   ``read_noise``², i.e. photon shot noise growing with the signal and a constant read-noise floor,
   spatially correlated over ``noise_grain`` px and mostly common to the three channels
   (``noise_chroma``), as demosaicing and the ISP leave it in real night video;
4. sRGB encode, 8-bit quantisation (round, clip);
5. JPEG compression at ``jpeg_quality``, as the benchmarks' frames are stored.

The defaults were calibrated against the real UAVDark135 ``person11`` frames in
``../shared/data/uavdark135_person11`` (mean ≈ 10/255 with R ≈ 2.6 × B, noise ≈ 1.1 grey levels
measured as std(grey − median3(grey)) after JPEG; :func:`frame_statistics` is that measurement),
and by eye for the grain: independent per-pixel noise of the same measured level looks far cleaner
than the real frames, because a 3×3 median removes little of a correlated grain.
``exposure_scale`` multiplies the whole illumination per frame, which is how sequences with
illumination variation (IV) are made. Everything is deterministic given the ``rng``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Optional

import cv2
import numba
import numpy as np


def _srgb_to_linear_lut() -> np.ndarray:
    c = np.arange(256, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


SRGB_TO_LINEAR = _srgb_to_linear_lut()


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4, dtype=np.float32) - 0.055)


#: 8-bit sRGB code of linear values on a 2^16 grid: a lookup instead of a power per pixel; the grid is
#: fine enough (≤ 0.05 code values per step even in the steepest, darkest part) for noisy night frames
LINEAR_GRID = 65535
LINEAR_TO_SRGB8 = np.clip(np.rint(linear_to_srgb(np.arange(LINEAR_GRID + 1) / LINEAR_GRID) * 255.0), 0, 255).astype(np.uint8)


def encode_srgb8(linear: np.ndarray) -> np.ndarray:
    index = np.clip(linear * np.float32(LINEAR_GRID) + np.float32(0.5), 0, LINEAR_GRID).astype(np.int32)
    return LINEAR_TO_SRGB8[index]


@dataclass(frozen=True)
class NightCamera:
    """Parameters of the night camera model (see the module docstring for what each step does)."""

    #: ambient illumination as a fraction of daylight, in linear light
    exposure: float = 0.016
    #: per-channel (B, G, R) colour of the ambient light: city sky glow is orange-brown
    ambient_colour: tuple[float, float, float] = (0.36, 0.66, 1.0)
    #: street lamps per frame (darkening) and their pool radius as a fraction of the image diagonal
    lamp_count: int = 3
    lamp_radius: float = 0.10
    #: peak lamp illumination relative to daylight (linear) and its colour (high-pressure sodium)
    lamp_strength: float = 0.06
    lamp_colour: tuple[float, float, float] = (0.2, 0.5, 1.0)
    #: Poissonian-Gaussian sensor noise in linear units: variance = shot_noise·signal + read_noise²
    shot_noise: float = 1.2e-4
    read_noise: float = 5.5e-4
    #: spatial correlation of the noise (Gaussian σ in pixels): demosaicing and the camera's ISP
    #: spread each photosite's noise over its neighbours, which gives real night video its coarse,
    #: coloured grain; 0 gives independent pixels
    noise_grain: float = 0.7
    #: share of the noise variance that differs between the colour channels (the rest is common to
    #: all three, as after the ISP's chroma denoising): 1 is fully independent channels
    noise_chroma: float = 0.35
    #: JPEG quality of the stored frame (0-100); None stores the 8-bit frame without compression
    jpeg_quality: Optional[int] = 90
    #: auto-exposure target: mean output intensity (0-255) the camera settles on for a sequence's
    #: first frame (see :meth:`auto_exposure`); real night UAV frames sit near 10
    target_mean: float = 10.0

    def as_dict(self) -> dict:
        return asdict(self)

    def lamp_map(self, shape: tuple[int, int], rng: np.random.Generator, count: Optional[int] = None) -> np.ndarray:
        """An H×W map of lamp pools (peak 1 each) at random places, for use with :meth:`render`."""
        height, width = shape
        count = self.lamp_count if count is None else count
        centres = rng.uniform((0, 0), (width, height), size=(count, 2))
        radii = self.lamp_radius * np.hypot(width, height) * rng.uniform(0.6, 1.4, count)
        return lamp_pools(shape, centres, radii)

    def auto_exposure(self, day_bgr: np.ndarray, lamp_map: Optional[np.ndarray] = None) -> float:
        """The ``exposure_scale`` that gives ``day_bgr`` a mean output of ``target_mean`` (noise-free).

        Like a camera's auto-exposure it is set once per sequence, on the first frame; later frames
        keep it, so illumination changes stay visible. Bisection on a log scale over 1/16-16×.
        """
        small = cv2.resize(day_bgr, None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA)
        lamps = None if lamp_map is None else cv2.resize(lamp_map, (small.shape[1], small.shape[0]),
                                                         interpolation=cv2.INTER_AREA)
        low, high = np.log(1 / 16), np.log(16.0)
        for _ in range(20):
            mid = 0.5 * (low + high)
            signal = SRGB_TO_LINEAR[small] * self._light(lamps, float(np.exp(mid)))
            if encode_srgb8(signal).mean() < self.target_mean:
                low = mid
            else:
                high = mid
        return float(np.exp(0.5 * (low + high)))

    def _light(self, lamp_map: Optional[np.ndarray], exposure_scale: float) -> np.ndarray:
        light = np.asarray(self.ambient_colour, np.float32) * np.float32(self.exposure)
        if lamp_map is not None:
            light = light + lamp_map[..., None] * (np.float32(self.lamp_strength) * np.asarray(self.lamp_colour, np.float32))
        return light * np.float32(exposure_scale)

    def render(self, day_bgr: np.ndarray, rng: np.random.Generator, lamp_map: Optional[np.ndarray] = None,
               exposure_scale: float = 1.0, encode: bool = True) -> np.ndarray:
        """The night frame (uint8 BGR, same size) of ``day_bgr``; JPEG-decoded again if ``encode``."""
        height, width = day_bgr.shape[:2]
        lamps = np.zeros((height, width), np.float32) if lamp_map is None else np.ascontiguousarray(lamp_map, np.float32)
        scale = np.float32(exposure_scale)
        ambient = np.asarray(self.ambient_colour, np.float32) * np.float32(self.exposure) * scale
        lamp = np.asarray(self.lamp_colour, np.float32) * np.float32(self.lamp_strength) * scale
        gaussian = correlated_noise(rng, day_bgr.shape, self.noise_grain, self.noise_chroma)
        night = _night_pixels(np.ascontiguousarray(day_bgr), lamps, ambient, lamp, np.float32(self.shot_noise),
                              np.float32(self.read_noise) ** 2, gaussian, SRGB_TO_LINEAR, LINEAR_TO_SRGB8)
        if encode and self.jpeg_quality is not None:
            night = cv2.imdecode(self.encode(night), cv2.IMREAD_COLOR)
        return night

    def encode(self, night: np.ndarray) -> np.ndarray:
        """The stored bytes of a night frame: JPEG at ``jpeg_quality`` (PNG when it is None)."""
        if self.jpeg_quality is None:
            ok, data = cv2.imencode(".png", night)
        else:
            ok, data = cv2.imencode(".jpg", night, [cv2.IMWRITE_JPEG_QUALITY, int(self.jpeg_quality)])
        assert ok
        return data


def correlated_noise(rng: np.random.Generator, shape: tuple, grain: float, chroma: float = 1.0) -> np.ndarray:
    """Unit-variance Gaussian noise H×W×3: a ``chroma`` share of its variance per channel, the rest common
    to the channels, blurred by a Gaussian of σ = ``grain`` px and re-normalised."""
    white = rng.standard_normal(shape, dtype=np.float32)
    if chroma < 1.0:
        common = rng.standard_normal(shape[:2], dtype=np.float32)[..., None]
        white = np.float32(np.sqrt(chroma)) * white + np.float32(np.sqrt(1.0 - chroma)) * common
    if grain <= 0:
        return white
    radius = max(1, int(np.ceil(3 * grain)))
    kernel = cv2.getGaussianKernel(2 * radius + 1, grain, cv2.CV_32F)
    gain = np.float32(1.0 / np.sqrt(((kernel @ kernel.T) ** 2).sum()))  # keeps the per-pixel variance at 1
    return cv2.sepFilter2D(white, -1, kernel, kernel, borderType=cv2.BORDER_REFLECT) * gain


@numba.njit(cache=True, nogil=True)
def _night_pixels(day, lamps, ambient, lamp, shot, read2, gaussian, to_linear, to_srgb8):
    """Steps 1-4 fused per pixel (one pass instead of a dozen full-frame temporaries)."""
    height, width, _ = day.shape
    out = np.empty_like(day)
    grid = np.float32(to_srgb8.shape[0] - 1)
    for y in range(height):
        for x in range(width):
            pool = lamps[y, x]
            for c in range(3):
                signal = to_linear[day[y, x, c]] * (ambient[c] + pool * lamp[c])
                noisy = signal + np.sqrt(shot * signal + read2) * gaussian[y, x, c]
                index = int(min(max(noisy * grid + np.float32(0.5), np.float32(0.0)), grid))
                out[y, x, c] = to_srgb8[index]
    return out


def lamp_pools(shape: tuple[int, int], centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Sum of lamp pools: inverse-square-like falloff 1 / (1 + (d / r)²)² around each centre."""
    height, width = shape
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float32)
    out = np.zeros(shape, np.float32)
    for (cx, cy), r in zip(centres, radii):
        d2 = ((xs - np.float32(cx)) ** 2 + (ys - np.float32(cy)) ** 2) / np.float32(r * r)
        out += 1.0 / (1.0 + d2) ** 2
    return out


@dataclass
class FrameStatistics:
    """Brightness, colour and noise of a frame, measured the way ``../shared``'s README measures UAVDark135."""

    mean: float  # all channels, 0-255
    mean_bgr: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))
    grey_mean: float = 0.0
    noise: float = 0.0  # std of (grey − 3×3 median of grey), grey levels

    @property
    def red_over_blue(self) -> float:
        return self.mean_bgr[2] / max(self.mean_bgr[0], 1e-9)


def frame_statistics(bgr: np.ndarray) -> FrameStatistics:
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    residual = grey.astype(np.float32) - cv2.medianBlur(grey, 3).astype(np.float32)
    mean_bgr = tuple(float(v) for v in bgr.reshape(-1, 3).mean(axis=0))
    return FrameStatistics(float(bgr.mean()), mean_bgr, float(grey.mean()), float(residual.std()))
