"""``synthdark``: the embedded paired day/night benchmark — procedurally rendered aerial video with exact ground truth.

Sixteen sequences (``car01``-``car09``, ``person01``-``person07``; 100-200 frames at 640×360) of a
UAV camera flying over a generated landscape (fields with crop rows, roads with lane markings, gabled
roofs with shadows, water, tree canopies) and following a vehicle on a road or a walking person.
The camera pans, zooms (scale change) and rolls slightly; trees partially occlude the target; cars
of the same colour and people in the same clothes are distractors.

Every sequence exists twice with identical geometry and ground truth: ``synthdark_day`` in daylight
and ``synthdark`` at night, rendered from the day frame by the project's camera model
(:mod:`datasets.camera`) with street lamps fixed on the ground along the roads. Sequences flagged IV
have their illumination change over time (factor ≥ 2.5: flying between lit and unlit areas); FM and
LR follow from the ground truth with UAV123's definitions. The day→night gap of a tracker, and how
much of it an enhancer recovers, is measured on these twins.

Geometry (trajectories, camera path, ground truth) is computed from the seed without rendering, so
loading the dataset is instant; a sequence's frames are rendered on first use (both twins at once,
≈ 2-3 s per sequence) and cached under ``$TOOLKIT_CACHE/synthdark``. Nothing depends on files
outside the package.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Optional

import cv2
import numpy as np

from datasets.attributes import derived_attributes
from datasets.base import Dataset, Sequence, list_images
from toolkit.core.cache import build_once, cache_dir
from toolkit.core.errors import ToolkitError
from toolkit.core.io import atomic_write_text, format_boxes, read_boxes, read_json
from toolkit.core.registry import DATASETS

if TYPE_CHECKING:
    from datasets.camera import NightCamera

VERSION = 1  # bump whenever rendering or geometry changes, so stale caches are not reused
FRAME_SIZE = (640, 360)
WORLD_SIZE = (1800, 1400)
DAY_JPEG_QUALITY = 95
#: the night shutter stays open for this fraction of the frame interval (1/40 s at 30 fps) to gather
#: light, so everything that moves is blurred; by day the shutter is short and frames are sharp
NIGHT_SHUTTER = 0.75
SHUTTER_SAMPLES = 5

#: name, target kind, and what the sequence is made to exercise: fast (FM), small (LR), lighting (IV)
RECIPES = (
    ("car01", "car", ""), ("car02", "car", "FM"), ("car03", "car", "IV"), ("car04", "car", "FM"),
    ("car05", "car", ""), ("car06", "car", "FM IV"), ("car07", "car", "LR"), ("car08", "car", "FM"),
    ("car09", "car", "IV"),
    ("person01", "person", "LR"), ("person02", "person", "LR IV"), ("person03", "person", ""),
    ("person04", "person", "LR"), ("person05", "person", "IV"), ("person06", "person", "LR FM"),
    ("person07", "person", "LR"),
)


@dataclass(frozen=True)
class Shape:
    """A target, distractor or occluder outline in world coordinates, drawn as filled polygons."""

    polygons: tuple  # ((k×2 float array, BGR colour), ...) relative to the object's centre, heading +x


# ----------------------------------------------------------------------------------------------
# the world


def _noise(rng: np.random.Generator, height: int, width: int, scales=(8, 32, 128), channels: int = 1) -> np.ndarray:
    out = np.zeros((height, width, channels), np.float32)
    for scale in scales:
        small = rng.standard_normal((max(2, height // scale), max(2, width // scale), channels)).astype(np.float32)
        out += cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC).reshape(height, width, channels)
    return out / len(scales)


def _road_path(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """A gently curving road across the world: a densely sampled cubic Bézier, edge to edge."""
    horizontal = rng.random() < 0.5
    span, other = (width, height) if horizontal else (height, width)
    ctrl = np.array([[0, rng.uniform(0.3, 0.7) * other], [span / 3, rng.uniform(0.2, 0.8) * other],
                     [2 * span / 3, rng.uniform(0.2, 0.8) * other], [span, rng.uniform(0.3, 0.7) * other]])
    t = np.linspace(0, 1, 600)[:, None]
    curve = ((1 - t) ** 3 * ctrl[0] + 3 * (1 - t) ** 2 * t * ctrl[1] + 3 * (1 - t) * t ** 2 * ctrl[2] + t ** 3 * ctrl[3])
    return curve if horizontal else curve[:, ::-1]


def _rect(length: float, width: float) -> np.ndarray:
    return np.array([[-length / 2, -width / 2], [length / 2, -width / 2], [length / 2, width / 2], [-length / 2, width / 2]])


def _rotate(points: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return points @ np.array([[c, s], [-s, c]])


def render_world(rng: np.random.Generator, roads: list[np.ndarray]) -> np.ndarray:
    """The landscape seen from above by day, uint8 BGR, WORLD_SIZE (trees are drawn later, above the targets)."""
    width, height = WORLD_SIZE
    grass = (np.array([96, 106, 102], np.float32) + 22 * _noise(rng, height, width)
             + 6 * _noise(rng, height, width, channels=3))
    world = grass.copy()
    palette = np.array([[105, 140, 160], [88, 100, 92], [92, 100, 112], [98, 118, 110], [130, 152, 165]], np.float32)
    for _ in range(26):  # fields with crop rows
        centre = rng.uniform((0, 0), (width, height))
        poly = (centre + _rotate(_rect(*rng.uniform(150, 420, 2)), rng.uniform(0, np.pi))).astype(np.int32)
        x0, y0 = np.maximum(poly.min(axis=0), 0)
        x1, y1 = np.minimum(poly.max(axis=0) + 1, (width, height))
        if x1 <= x0 or y1 <= y0:
            continue
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillConvexPoly(mask, poly - (x0, y0), 1)
        angle, period = rng.uniform(0, np.pi), rng.uniform(5, 14)
        ys, xs = np.mgrid[y0:y1, x0:x1].astype(np.float32)
        rows = 0.85 + 0.15 * np.sin(2 * np.pi * (xs * np.cos(angle) + ys * np.sin(angle)) / period)
        colour = palette[rng.integers(len(palette))] * rng.uniform(0.85, 1.15)
        inside = mask > 0
        world[y0:y1, x0:x1][inside] = (colour * rows[..., None])[inside]
    if rng.random() < 0.7:  # a pond or river bend
        mask = np.zeros((height, width), np.uint8)
        centre = rng.uniform((200, 200), (width - 200, height - 200))
        cv2.ellipse(mask, tuple(int(v) for v in centre), tuple(int(v) for v in rng.uniform(80, 220, 2)),
                    float(rng.uniform(0, 180)), 0, 360, 1, -1)
        water = np.array([95, 80, 45], np.float32) + 12 * _noise(rng, height, width, (4, 16), 3)
        world[mask > 0] = water[mask > 0]
    for _ in range(40):  # buildings: shadow, then a gabled roof in two shades
        centre = rng.uniform((0, 0), (width, height))
        angle = rng.uniform(0, np.pi)
        size = rng.uniform(30, 80, 2)
        body = centre + _rotate(_rect(*size), angle)
        cv2.fillConvexPoly(world, (body + (7, 9)).astype(np.int32), (25, 35, 35))
        colour = np.array([[60, 60, 170], [90, 90, 95], [60, 90, 140], [150, 150, 150]][rng.integers(4)], np.float32)
        half = _rect(size[0], size[1] / 2)
        for sign, shade in ((-1, 1.0), (1, 0.7)):
            part = centre + _rotate(half + (0, sign * size[1] / 4), angle)
            cv2.fillConvexPoly(world, part.astype(np.int32), tuple(float(v) for v in colour * shade))
    for road in roads:  # asphalt, white edges, dashed centre line
        pts = road.astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(world, [pts], False, (235, 235, 235), 42, cv2.LINE_AA)
        cv2.polylines(world, [pts], False, (85, 85, 88), 38, cv2.LINE_AA)
        for k in range(0, len(road) - 6, 12):
            cv2.line(world, tuple(road[k].astype(int)), tuple(road[k + 5].astype(int)), (220, 220, 220), 2, cv2.LINE_AA)
    world *= 1 + 0.06 * _noise(rng, height, width, (2, 6))
    return np.clip(world, 0, 255).astype(np.uint8)


def lamp_positions(rng: np.random.Generator, roads: list[np.ndarray]) -> np.ndarray:
    """Street lamps every ~160 px along each road, 30 px to the side, plus a few in yards."""
    lamps = []
    for road in roads:
        seg = np.linalg.norm(np.diff(road, axis=0), axis=1)
        arc = np.r_[0, np.cumsum(seg)]
        for s in np.arange(rng.uniform(0, 160), arc[-1], 160 * rng.uniform(0.8, 1.6)):
            k = int(np.searchsorted(arc, s))
            k = min(max(k, 1), len(road) - 1)
            tangent = road[k] - road[k - 1]
            normal = np.array([-tangent[1], tangent[0]]) / (np.linalg.norm(tangent) + 1e-9)
            lamps.append(road[k] + normal * 30 * (1 if rng.random() < 0.5 else -1))
    lamps += list(rng.uniform((0, 0), WORLD_SIZE, (4, 2)))
    return np.asarray(lamps)


# ----------------------------------------------------------------------------------------------
# targets and camera: pure geometry, so the ground truth never needs rendering


def car_shape(colour: np.ndarray) -> Shape:
    """A car seen from above, 34×15 px at zoom 1: body, windscreen, roof, rear window."""
    length, width = 34.0, 15.0
    return Shape(((_rect(length, width), colour), (_rect(length * 0.22, width * 0.8) + (length * 0.18, 0), colour * 0.35),
                  (_rect(length * 0.3, width * 0.78) - (length * 0.08, 0), np.minimum(colour * 1.25 + 20, 255)),
                  (_rect(length * 0.12, width * 0.75) - (length * 0.36, 0), colour * 0.4)))


def person_shape(colour: np.ndarray) -> Shape:
    """A walking person seen from above: shoulders, head and two arms."""
    circle = np.stack([np.cos(np.linspace(0, 2 * np.pi, 12, endpoint=False)),
                       np.sin(np.linspace(0, 2 * np.pi, 12, endpoint=False))], axis=1)
    return Shape(((circle * (5.5, 7.5), colour), (circle * 3.0 + (0.5, 0), np.array([60, 90, 130], np.float32)),
                  (circle * (2.2, 1.6) - (4.5, 3.5), colour * 0.6), (circle * (2.2, 1.6) - (4.5, -3.5), colour * 0.6)))


def _path_along(road: np.ndarray, start: float, speeds: np.ndarray, lane: float):
    seg = np.linalg.norm(np.diff(road, axis=0), axis=1)
    arc = np.r_[0, np.cumsum(seg)]
    s = np.clip(start + np.r_[0, np.cumsum(speeds[1:])], 0, arc[-1] - 1)
    x, y = np.interp(s, arc, road[:, 0]), np.interp(s, arc, road[:, 1])
    dx, dy = np.gradient(x), np.gradient(y)
    heading = np.unwrap(np.arctan2(dy, dx))
    return np.c_[x - lane * np.sin(heading), y + lane * np.cos(heading)], heading


@dataclass
class SequenceGeometry:
    """Everything about one sequence except its pixels."""

    index: int
    name: str
    kind: str
    flags: str
    seed: int
    frames: int
    roads: list
    target_xy: np.ndarray  # frames × 2, world
    target_heading: np.ndarray
    target_shape: Shape
    distractors: list  # (frames × 2 positions, headings, Shape)
    trees: np.ndarray  # k × 3: x, y, radius (world)
    camera: np.ndarray  # frames × 2×3 affine world → image
    exposure: np.ndarray  # frames: illumination factor over time (IV)

    def ground_truth(self) -> np.ndarray:
        """Axis-aligned box of the target's whole outline in every frame (also where occluded), clipped to the frame."""
        outline = np.concatenate([p for p, _ in self.target_shape.polygons])
        boxes = np.zeros((self.frames, 4))
        width, height = FRAME_SIZE
        for i in range(self.frames):
            pts = _to_image(self.camera[i], self.target_xy[i] + _rotate(outline, self.target_heading[i]))
            x0, y0 = np.clip(pts.min(axis=0), 0, (width, height))
            x1, y1 = np.clip(pts.max(axis=0), 0, (width, height))
            boxes[i] = (x0, y0, x1 - x0, y1 - y0)
        return np.round(boxes, 2)


def _to_image(affine: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ affine[:, :2].T + affine[:, 2]


def _smooth_curve(rng: np.random.Generator, t: np.ndarray, amplitude: float, cycles=(0.05, 0.3)) -> np.ndarray:
    """A slow random wobble: two sines of 0.05-0.3 Hz (t in seconds), peak about ``amplitude``."""
    freq, phase = rng.uniform(*cycles, 2), rng.uniform(0, 2 * np.pi, 2)
    return amplitude * 0.5 * (np.sin(2 * np.pi * freq[0] * t + phase[0]) + np.sin(2 * np.pi * freq[1] * t + phase[1]))


def make_geometry(index: int, seed: int = 0) -> SequenceGeometry:
    name, kind, flags = RECIPES[index]
    rng = np.random.default_rng([seed, index, VERSION])
    frames = int(rng.integers(100, 201))
    t = np.arange(frames) / 30.0
    width, height = WORLD_SIZE
    roads = [_road_path(rng, width, height) for _ in range(2)]
    # muted, common vehicle and clothing colours: silver, dark red, navy, black, white, beige
    colour = np.array([[150, 150, 145], [40, 40, 130], [90, 50, 30], [35, 35, 38], [205, 205, 200], [120, 150, 170]]
                      [rng.integers(6)], np.float32)
    road = roads[0]
    distractors = []
    if kind == "car":
        speed = rng.uniform(15, 18) if "FM" in flags else rng.uniform(2.5, 6)
        speeds = np.full(frames, speed) * (1 + 0.15 * np.sin(2 * np.pi * rng.uniform(0.1, 0.3) * t))
        total = np.linalg.norm(np.diff(road, axis=0), axis=1).sum()
        start = rng.uniform(0.1, 0.9) * max(total - speeds.sum(), 1)
        lane = 9.0 * (1 if rng.random() < 0.5 else -1)
        xy, heading = _path_along(road, start, speeds, lane)
        shape = car_shape(colour)
        for k in range(int(rng.integers(1, 3))):  # same-colour cars ahead/behind, other lane
            offset = rng.uniform(50, 110) * (1 if k % 2 == 0 else -1)
            d_xy, d_heading = _path_along(road, start + offset, speeds * rng.uniform(0.9, 1.1), -lane if k else lane)
            distractors.append((d_xy, d_heading, car_shape(colour * rng.uniform(0.9, 1.1))))
        # LR: 34×15 px at ≤ 0.5 zoom is < 400 px²; others stay ≥ 400 px² at the zoom's low point (×0.7)
        zoom0 = 0.5 if "LR" in flags else (1.6 if "FM" in flags else rng.uniform(1.3, 1.7))
    else:
        centre = rng.uniform((300, 300), (width - 300, height - 300))
        speed = rng.uniform(1.0, 2.0)
        heading = rng.uniform(0, 2 * np.pi) + np.cumsum(_smooth_curve(rng, t, 0.06))
        xy = centre + np.cumsum(np.c_[np.cos(heading), np.sin(heading)] * speed, axis=0)
        shape = person_shape(colour)
        for _ in range(int(rng.integers(1, 3))):  # people in the same clothes nearby
            d_heading = heading + rng.uniform(-0.6, 0.6)
            d_xy = xy[0] + rng.uniform(40, 70, 2) * np.where(rng.random(2) < 0.5, -1, 1) + np.cumsum(np.c_[np.cos(d_heading), np.sin(d_heading)] * speed * rng.uniform(0.7, 1.2), axis=0)
            distractors.append((d_xy, d_heading, person_shape(colour * rng.uniform(0.9, 1.1))))
        zoom0 = rng.uniform(0.9, 1.3) if "LR" in flags else rng.uniform(2.6, 3.2)
    # trees beside the path, overlapping 30-60 % of the target's width as it passes: partial occlusion
    heading = np.asarray(heading) * np.ones(frames)
    half_width = 7.5 if kind == "car" else 5.5
    picks = rng.choice(np.arange(frames // 5, frames), size=int(rng.integers(1, 4)), replace=False)
    radius = rng.uniform(1.2, 2.0, len(picks)) * half_width
    side = np.where(rng.random(len(picks)) < 0.5, -1.0, 1.0)
    normal = np.c_[-np.sin(heading[picks]), np.cos(heading[picks])] * side[:, None]
    offset = radius + rng.uniform(-0.2, 0.4, len(picks)) * half_width
    trees = np.c_[xy[picks] + normal * offset[:, None], radius]
    scatter = np.c_[rng.uniform((0, 0), WORLD_SIZE, (60, 2)), rng.uniform(10, 28, 60)]
    # other trees keep clear of the path, so no tree ever hides the whole target
    clearance = np.min(np.linalg.norm(scatter[:, None, :2] - xy[None, ::4], axis=2), axis=1)
    trees = np.r_[trees, scatter[clearance > scatter[:, 2] + 3 * half_width]]
    # camera: a pilot re-centres on the target every `step` frames with a smooth move (so the target
    # drifts across the view at its own speed in between), plus drift; zoom (scale change) and roll
    step = int(np.clip(220 / (zoom0 * speed), 8, 60))
    keys = np.arange(0, frames + step, step)
    velocity_end = xy[-1] - xy[-2]
    key_xy = xy[np.minimum(keys, frames - 1)] + np.maximum(keys - (frames - 1), 0)[:, None] * velocity_end
    j = np.arange(frames) // step
    u = (np.arange(frames) % step) / step
    w = (u * u * (3 - 2 * u))[:, None]
    drift = 0.12 * np.array(FRAME_SIZE) / zoom0
    centre = key_xy[j] * (1 - w) + key_xy[j + 1] * w + np.c_[_smooth_curve(rng, t, drift[0]), _smooth_curve(rng, t, drift[1])]
    if "FM" in flags and kind == "person":  # a gusty wind shakes the camera: the target jumps in the image
        centre = centre + np.c_[np.sin(2 * np.pi * 2.5 * t), np.cos(2 * np.pi * 1.9 * t)] * 40.0
    zoom = zoom0 * np.exp(_smooth_curve(rng, t, 0.35))
    roll = rng.uniform(-np.pi, np.pi) + _smooth_curve(rng, t, np.radians(8))
    cam = np.zeros((frames, 2, 3))
    for i in range(frames):
        c, s = np.cos(roll[i]) * zoom[i], np.sin(roll[i]) * zoom[i]
        linear = np.array([[c, -s], [s, c]])
        cam[i, :, :2] = linear
        cam[i, :, 2] = np.array(FRAME_SIZE) / 2 - linear @ centre[i]
    if "IV" in flags:  # flying between lit and unlit areas: illumination changes by ≥ 2.5×
        depth = np.log(rng.uniform(2.5, 4.0)) * (1 if rng.random() < 0.5 else -1)
        mid, width_t = rng.uniform(0.3, 0.7) * t[-1], rng.uniform(0.3, 0.8)
        exposure = np.exp(depth / (1 + np.exp(-(t - mid) / width_t * 4)))
    else:
        exposure = np.ones(frames)
    return SequenceGeometry(index, name, kind, flags, seed, frames, roads, xy, heading,
                            shape, distractors, trees, cam, exposure)


# ----------------------------------------------------------------------------------------------
# rendering


def _draw_shape(frame: np.ndarray, affine: np.ndarray, xy: np.ndarray, heading: float, shape: Shape) -> None:
    for points, colour in shape.polygons:
        pts = _to_image(affine, xy + _rotate(points, heading))
        cv2.fillPoly(frame, [np.round(pts * 16).astype(np.int32)], tuple(float(c) for c in colour), cv2.LINE_AA, shift=4)


def _at(values: np.ndarray, time: float) -> np.ndarray:
    """Linear interpolation of a per-frame array at a fractional frame index (clamped to the sequence)."""
    i = int(np.clip(np.floor(time), 0, len(values) - 2)) if len(values) > 1 else 0
    f = float(np.clip(time - i, 0.0, 1.0)) if len(values) > 1 else 0.0
    return values[i] * (1 - f) + values[min(i + 1, len(values) - 1)] * f


def render_frame(geometry: SequenceGeometry, world: np.ndarray, time: float) -> np.ndarray:
    """The day view (uint8 BGR) at a possibly fractional frame index: world, cars/people, then tree canopies."""
    affine = _at(geometry.camera, time)
    frame = cv2.warpAffine(world, affine, FRAME_SIZE, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    for d_xy, d_heading, d_shape in geometry.distractors:
        _draw_shape(frame, affine, _at(d_xy, time), float(_at(np.asarray(d_heading), time)), d_shape)
    _draw_shape(frame, affine, _at(geometry.target_xy, time), float(_at(geometry.target_heading, time)),
                geometry.target_shape)
    zoom = float(np.hypot(*affine[0, :2]))
    centres = _to_image(affine, geometry.trees[:, :2])
    radii = geometry.trees[:, 2] * zoom
    visible = ((centres > -radii[:, None]) & (centres < np.array(FRAME_SIZE) + radii[:, None])).all(axis=1)
    for (cx, cy), r in zip(centres[visible], radii[visible]):  # canopies above everything: partial occlusion
        cv2.circle(frame, (int(cx * 16), int(cy * 16)), int(r * 16), (35, 75, 40), -1, cv2.LINE_AA, 4)
        cv2.circle(frame, (int((cx - r / 4) * 16), int((cy - r / 4) * 16)), int(r * 8), (45, 100, 55), -1, cv2.LINE_AA, 4)
    return frame


def motion_blurred(geometry: SequenceGeometry, world: np.ndarray, index: int, sharp: np.ndarray) -> np.ndarray:
    """The view integrated over the night shutter: sub-frames averaged in linear light, centred on the frame time."""
    from datasets.camera import SRGB_TO_LINEAR, encode_srgb8

    offsets = np.linspace(-NIGHT_SHUTTER / 2, NIGHT_SHUTTER / 2, SHUTTER_SAMPLES)
    total = np.zeros(sharp.shape, np.float32)
    for offset in offsets:
        view = sharp if offset == 0 else render_frame(geometry, world, index + float(offset))
        total += SRGB_TO_LINEAR[view]
    return encode_srgb8(total / len(offsets))


def render_twins(geometry: SequenceGeometry, out: Path, camera: Optional[NightCamera] = None) -> None:
    """Write ``out/day/%06d.jpg`` and ``out/night/%06d.jpg`` for every frame of ``geometry`` (``camera``:
    the night camera model, its defaults if None)."""
    # the camera model's numba kernels load with it: imported to render, not to declare the dataset
    from datasets.camera import NightCamera

    camera = NightCamera() if camera is None else camera
    rng = np.random.default_rng([geometry.seed, geometry.index, VERSION, 1])
    world = render_world(rng, geometry.roads)
    lamps = lamp_positions(rng, geometry.roads)
    lamp_world = _lamp_map_world(lamps, rng)
    (out / "day").mkdir(parents=True)
    (out / "night").mkdir()
    noise_rng = np.random.default_rng([geometry.seed, geometry.index, VERSION, 2])
    exposure_scale = None
    for i in range(geometry.frames):
        frame = render_frame(geometry, world, float(i))
        lamp_map = cv2.warpAffine(lamp_world, geometry.camera[i], FRAME_SIZE, flags=cv2.INTER_LINEAR,
                                  borderMode=cv2.BORDER_REFLECT)
        if exposure_scale is None:
            exposure_scale = camera.auto_exposure(frame, lamp_map)
        scene = motion_blurred(geometry, world, i, frame)
        night = camera.render(scene, noise_rng, lamp_map, exposure_scale * float(geometry.exposure[i]), encode=False)
        ok, day_bytes = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, DAY_JPEG_QUALITY])
        (out / "day" / f"{i + 1:06d}.jpg").write_bytes(day_bytes.tobytes())
        (out / "night" / f"{i + 1:06d}.jpg").write_bytes(camera.encode(night).tobytes())


def _lamp_map_world(lamps: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Lamp pools on the ground, computed at 1/4 resolution (they are smooth) and upsampled."""
    from datasets.camera import lamp_pools

    width, height = WORLD_SIZE
    small = lamp_pools((height // 4, width // 4), lamps / 4, rng.uniform(12, 22, len(lamps)))
    return cv2.resize(small, (width, height), interpolation=cv2.INTER_LINEAR)


# ----------------------------------------------------------------------------------------------
# the dataset


@dataclass
class SynthDarkSequence(Sequence):
    """A sequence whose frames (both twins) are rendered into the cache the first time they are needed."""

    geometry: Optional[SequenceGeometry] = None
    light: str = "night"

    @property
    def frame_paths(self) -> list[Path]:
        if self._frame_paths is None:
            _render_job(self.geometry, self.frame_dir.parent)
            self._frame_paths = list_images(self.frame_dir)
        return self._frame_paths


def _render_job(geometry: SequenceGeometry, folder: Path) -> str:
    build_once(folder, lambda tmp: render_twins(geometry, tmp))
    return geometry.name


class SynthDarkDataset(Dataset):
    def prepare(self, sequences=None, workers: int = 1, progress: bool = True) -> None:
        """Render every missing sequence (both twins), ``workers`` processes at a time, with a progress bar."""
        from concurrent.futures import ProcessPoolExecutor
        import multiprocessing

        from tqdm import tqdm

        missing = [s for s in (sequences or self.sequences) if not s.frame_dir.parent.is_dir()]
        if not missing:
            return
        with tqdm(total=len(missing), desc=f"rendering {self.name}", unit="seq", disable=None if progress else True) as bar:
            if workers <= 1:
                for seq in missing:
                    _render_job(seq.geometry, seq.frame_dir.parent)
                    bar.update(1)
                return
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(workers, len(missing)), mp_context=context) as pool:
                for _ in pool.map(_render_job, [s.geometry for s in missing], [s.frame_dir.parent for s in missing]):
                    bar.update(1)


#: written beside a render's annotations: the version and seed its frames and ground truth come from
RENDER_RECORD = "render.json"


def _resolve_seed(root: Path, seed: Optional[int]) -> int:
    """The seed of the render in ``root``: the one it records, else ``seed`` (default 0); a different
    explicit ``seed`` is an error (its ground truth would not belong to the frames there)."""
    record = root / RENDER_RECORD
    if not record.is_file():
        return 0 if seed is None else seed
    data = read_json(record, "synthdark render record")
    recorded = data.get("seed") if isinstance(data, dict) else None
    if not isinstance(recorded, int) or isinstance(recorded, bool):
        raise ToolkitError('unreadable synthdark render record: expected {"seed": <integer>, ...}', record)
    if seed is not None and seed != recorded:
        raise ToolkitError(f"this root holds the synthdark render of seed {recorded}, not {seed}", record)
    return int(recorded)


def load_synthdark(light: str = "night", root: str | Path | None = None, seed: Optional[int] = None) -> Dataset:
    """Geometry and ground truth now; frames rendered on first use into ``root`` (default: the cache).

    With ``root`` and no ``seed``, the seed is the one the render there records (so ``--root`` of a
    render with another seed is scored against its own ground truth), else 0."""
    if root is None:
        seed = 0 if seed is None else seed
        root = cache_dir("synthdark", f"v{VERSION}_seed{seed}")
    else:
        root = Path(root)
        seed = _resolve_seed(root, seed)
    sequences = []
    for index, (name, _, flags) in enumerate(RECIPES):
        geometry = make_geometry(index, seed)
        gt = geometry.ground_truth()
        attributes = {"IV": "IV" in flags, **derived_attributes(gt)}
        sequences.append(SynthDarkSequence(name, gt, frame_dir=root / name / light, attributes=attributes,
                                           geometry=geometry, light=light))
    _write_annotations(root, sequences, seed)
    return SynthDarkDataset("synthdark" if light == "night" else f"synthdark_{light}", root, sequences)


def _write_annotations(root: Path, sequences: list[SynthDarkSequence], seed: int) -> None:
    """anno/<seq>.txt, attributes.json and the render record beside the frames, for users and other
    tools (written once). A root annotated before renders recorded their seed is checked instead: its
    annotations must be this seed's ground truth."""
    marker, record = root / "attributes.json", root / RENDER_RECORD
    if marker.exists():
        if not record.exists():
            first = root / "anno" / f"{sequences[0].name}.txt"
            if first.is_file() and not np.array_equal(read_boxes(first), np.asarray(sequences[0].ground_truth)):
                raise ToolkitError(f"annotations are not the ground truth of synthdark seed {seed} (rendered with "
                                   "another seed, or by an older version): render it afresh in another folder", first)
            atomic_write_text(record, json.dumps({"version": VERSION, "seed": seed}) + "\n")
        return
    for seq in sequences:
        atomic_write_text(root / "anno" / f"{seq.name}.txt", format_boxes(seq.ground_truth))
    atomic_write_text(marker, json.dumps({s.name: s.attributes for s in sequences}, indent=1))
    atomic_write_text(record, json.dumps({"version": VERSION, "seed": seed}) + "\n")


def load_synthdark_night(root: str | Path | None = None, seed: Optional[int] = None) -> Dataset:
    """The embedded night benchmark (default): 16 rendered aerial sequences through the night camera model."""
    return load_synthdark("night", root, seed)


def load_synthdark_day(root: str | Path | None = None, seed: Optional[int] = None) -> Dataset:
    """The day twins of synthdark: same geometry and ground truth in normal light."""
    return load_synthdark("day", root, seed)


#: the render our enhancer weights are trained on: seed 0 is the benchmark, so training never sees it
TRAINING_SEED = 1


def training_frames(folder: str | Path, seed: int = TRAINING_SEED, every: int = 8, workers: int = 2) -> list[Path]:
    """Link every ``every``-th day frame of the synthdark render with ``seed`` into ``folder``
    (``<seq>_<frame>.jpg``, rendered first if missing): the normal-light images ``make weights``
    trains the enhancers on, a different scene set from the seed-0 benchmark."""
    if seed == 0:
        raise ToolkitError("seed 0 is the synthdark benchmark itself: train on another seed")
    dataset = load_synthdark_day(seed=seed)
    dataset.prepare(workers=workers)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    links = []
    for sequence in dataset.sequences:
        for frame in sequence.frame_paths[::every]:
            link = folder / f"{sequence.name}_{frame.name}"
            if not link.is_symlink():
                link.symlink_to(frame)
            links.append(link)
    return links


DATASETS.declare("synthdark", f"{__name__}:load_synthdark_night")  # described by its docstring
DATASETS.declare("synthdark_day", f"{__name__}:load_synthdark_day")  # described by its docstring
