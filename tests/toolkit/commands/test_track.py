"""``toolkit track`` end to end on videos written here, and its boxes against ``toolkit run``'s.

Fair comparison with ``toolkit run``: a video is lossy (mp4v re-encodes every frame), so the video's
decoded frames are written back, losslessly (PNG), into a ``folder`` dataset with the sequence's
ground truth, and ``toolkit.run.run`` on that folder must give exactly the boxes ``toolkit track``
gave on the video. The image-folder source is also checked against ``toolkit run`` on the darkened
dataset itself, where both read the very same files.
"""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import pytest

from tests.conftest import shared_path
from toolkit.cli import main
from toolkit.core.io import format_boxes, read_boxes
from toolkit.run import PluginSpec, RunSpec, run

COMBOS = [("nanotrack", "identity", "patch"), ("nanotrack", "darklighter", "patch"),
          ("csrt", "identity", "frame"), ("csrt", "darklighter", "frame")]
LATENCY_HEADER = "frame,decode_ms,enhancer_ms,tracker_ms,total_ms"


def write_video(frames, path, fps=30.0):
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    assert writer.isOpened(), "this OpenCV build has no mp4v encoder"
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def decode_video(path):
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    return frames


def box_arg(box):
    return ",".join(repr(float(v)) for v in box)


NIGHT_FRAMES = 10  # of S0601's 40: every check below is an equality of boxes, frame by frame


@pytest.fixture(scope="module")
def night(tmp_path_factory):
    """Darkened uav123_mini S0601 (its first frames, 1024×540): the frames, ground truth, a video of
    them, and the video decoded back."""
    import shutil

    from datasets.darken import darken_dataset
    from datasets.base import list_images, read_image
    from toolkit.core.registry import create_dataset

    tmp = tmp_path_factory.mktemp("night")
    day = shared_path("data", "uav123_mini")
    (tmp / "day" / "data_seq" / "S0601").mkdir(parents=True)
    (tmp / "day" / "anno").mkdir()
    for path in list_images(day / "data_seq" / "S0601")[:NIGHT_FRAMES]:
        shutil.copy(path, tmp / "day" / "data_seq" / "S0601" / path.name)
    rows = (day / "anno" / "S0601.txt").read_text().splitlines()[:NIGHT_FRAMES]
    (tmp / "day" / "anno" / "S0601.txt").write_text("\n".join(rows) + "\n")
    root = darken_dataset(create_dataset("uavdark135", root=tmp / "day"), tmp / "night", progress=False)
    frames_dir = root / "data_seq" / "S0601"
    frames = [read_image(p) for p in list_images(frames_dir)]
    gt = read_boxes(root / "anno" / "S0601.txt")
    assert len(frames) == len(gt) == NIGHT_FRAMES
    video = write_video(frames, tmp / "S0601.mp4")
    decoded = decode_video(video)
    assert len(decoded) == len(frames)
    folder = tmp / "decoded" / "S0601"
    folder.mkdir(parents=True)
    for i, frame in enumerate(decoded):
        cv2.imwrite(str(folder / f"{i + 1:06d}.png"), frame)
    (folder / "groundtruth_rect.txt").write_text(format_boxes(gt))
    return {"root": root, "frames_dir": frames_dir, "gt": gt, "video": video, "decoded": folder, "tmp": tmp}


@pytest.fixture(scope="module")
def person11(tmp_path_factory):
    """Real night frames 00001..00011 of UAVDark135 person11, resized to 640×360, as an mp4v video."""
    folder = shared_path("data", "uavdark135_person11")
    frames = [cv2.resize(cv2.imread(str(folder / f"{i:05d}.jpg")), (640, 360), interpolation=cv2.INTER_AREA)
              for i in range(1, 12)]
    return write_video(frames, tmp_path_factory.mktemp("person11") / "person11.mp4")


PERSON11_INIT = "348.3,172.7,36.7,122"  # the goldens' 1045,518,110,366 on the 1920×1080 frame, / 3


def track(video, tracker, enhancer, mode, init, out, *extra):
    return main(["track", "--video", str(video), "--tracker", tracker, "--enhancer", enhancer, "--mode", mode,
                 "--init", init, "--out", str(out), *extra])


@pytest.mark.parametrize("tracker,enhancer,mode", COMBOS)
def test_track_on_person11_video_writes_parseable_outputs(person11, tmp_path, capsys, tracker, enhancer, mode):
    out = tmp_path / "out"
    assert track(person11, tracker, enhancer, mode, PERSON11_INIT, out) == 0
    printed = capsys.readouterr().out
    print(printed)  # the summary, for -s
    assert "effective FPS" in printed and "budget 33 ms" in printed and "0 dropped" in printed
    boxes = read_boxes(out / "boxes.txt")
    assert boxes.shape == (11, 4)
    np.testing.assert_allclose(boxes[0], [348.3, 172.7, 36.7, 122])
    lines = (out / "latency.csv").read_text().splitlines()
    assert lines[0] == LATENCY_HEADER and len(lines) == 12
    table = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert (table[:, 1:] >= 0).all() and np.array_equal(table[:, 0], np.arange(11))
    np.testing.assert_allclose(table[:, 4], table[:, 1:4].sum(axis=1), atol=2e-3)
    if enhancer != "identity":
        assert (table[:, 2] > 0.1).all()  # DarkLighter's time is booked as enhancer time
    capture = cv2.VideoCapture(str(out / "annotated.mp4"))
    assert capture.isOpened() and int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 11
    assert int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)) == (1280 if enhancer != "identity" else 640)
    capture.release()
    assert not list(out.glob(".*"))  # no temporary left behind


@pytest.mark.parametrize("tracker,enhancer,mode", COMBOS)
def test_boxes_on_darkened_video_equal_toolkit_run(night, tmp_path, capsys, tracker, enhancer, mode):
    from toolkit.core.registry import create_dataset

    init = box_arg(night["gt"][0])
    spec = RunSpec(tracker, enhancer, mode=mode)
    # video source vs toolkit run on the video's frames decoded back losslessly
    assert track(night["video"], tracker, enhancer, mode, init, tmp_path / "video") == 0
    folders = run(create_dataset("folder", root=night["decoded"]), [spec], tmp_path / "run_video", progress=False)
    expected = read_boxes(folders[spec.run_name] / "S0601.txt")
    assert np.array_equal(read_boxes(tmp_path / "video" / "boxes.txt"), expected)
    # image-folder source vs toolkit run on the darkened dataset: the very same files
    assert track(night["frames_dir"], tracker, enhancer, mode, init, tmp_path / "folder") == 0
    folders = run(create_dataset("uavdark135", root=night["root"]).select(["S0601"]), [spec], tmp_path / "run",
                  progress=False)
    expected = read_boxes(folders[spec.run_name] / "S0601.txt")
    assert np.array_equal(read_boxes(tmp_path / "folder" / "boxes.txt"), expected)
    capsys.readouterr()


def test_onnxruntime_backend_tracks_like_run_and_like_torch(night, tmp_path, capsys):
    from toolkit.core.registry import create_dataset

    init = box_arg(night["gt"][0])
    assert track(night["frames_dir"], "nanotrack", "darklighter", "patch", init, tmp_path / "ort",
                 "--enhancer-backend", "onnxruntime") == 0
    assert "pipeline FPS" in capsys.readouterr().out
    ours = read_boxes(tmp_path / "ort" / "boxes.txt")
    dataset = create_dataset("uavdark135", root=night["root"]).select(["S0601"])
    specs = [RunSpec("nanotrack", PluginSpec("enhancer", "darklighter", params), mode="patch", name=name)
             for name, params in (("ort", {"backend": "onnxruntime"}), ("torch", {}))]
    folders = run(dataset, specs, tmp_path / "run", progress=False)
    assert np.array_equal(ours, read_boxes(folders["ort"] / "S0601.txt"))
    # the maps differ from torch's by float rounding only: the boxes stay within a pixel
    assert np.abs(ours - read_boxes(folders["torch"] / "S0601.txt")).max() < 1.0


def test_no_video_writes_no_mp4_and_tracks_the_same(person11, tmp_path, capsys):
    assert track(person11, "nanotrack", "darklighter", "patch", PERSON11_INIT, tmp_path / "a") == 0
    assert track(person11, "nanotrack", "darklighter", "patch", PERSON11_INIT, tmp_path / "b", "--no-video") == 0
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == ["boxes.txt", "latency.csv"]
    assert np.array_equal(read_boxes(tmp_path / "a" / "boxes.txt"), read_boxes(tmp_path / "b" / "boxes.txt"))
    capsys.readouterr()


def test_start_skips_earlier_frames(night, tmp_path, capsys):
    init = box_arg(night["gt"][5])
    assert track(night["frames_dir"], "kcf", "identity", "roi", init, tmp_path, "--start", "5") == 0
    boxes = read_boxes(tmp_path / "boxes.txt")
    assert len(boxes) == len(night["gt"]) - 5
    assert (tmp_path / "latency.csv").read_text().splitlines()[1].startswith("5,")
    capsys.readouterr()


def test_show_without_display_is_one_line_error(person11, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert track(person11, "csrt", "identity", "frame", PERSON11_INIT, tmp_path, "--show") == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("toolkit: error: --show needs a display") and "\n" not in err


@pytest.mark.parametrize("video,init,message", [
    ("missing.mp4", "1,2,3,4", "video not found"),
    ("garbage.mp4", "1,2,3,4", "cannot read video"),
    (None, "1,2,3", "--init expects x,y,w,h"),
    (None, "1,2,0,4", "positive width and height"),
    (None, "5000,2,3,4", "outside the 640×360 frame"),
    (None, "1,2,3,4 --start 99", "no frame 99"),
])
def test_bad_input_is_one_line_error(person11, tmp_path, capsys, video, init, message):
    (tmp_path / "garbage.mp4").write_bytes(b"not a video")
    init, *extra = init.split(" ")
    source = person11 if video is None else tmp_path / video
    assert track(source, "csrt", "identity", "frame", init, tmp_path / "out", *extra) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not (tmp_path / "out").exists()  # a failed run leaves no empty output folder


class FakeCamera:
    """A live source: a new frame every 2 ms, 60 frames, numbered in pixel (0, 0)."""

    def __init__(self, count=60, period=0.002):
        self.count, self.period, self.sent = count, period, 0
        self.lock = threading.Lock()

    def read(self):
        time.sleep(self.period)
        with self.lock:
            if self.sent >= self.count:
                return False, None
            frame = np.full((8, 8, 3), 0, np.uint8)
            frame[0, 0, 0] = self.sent
            self.sent += 1
            return True, frame

    def release(self):
        pass


def test_live_source_drops_stale_frames_and_keeps_the_newest():
    from toolkit.apps.track import CaptureSource

    source = CaptureSource(FakeCamera(), "fake", live=True, max_latency_ms=5)
    seen = []
    for frame, _ in source.frames():
        seen.append(int(frame[0, 0, 0]))
        time.sleep(0.02)  # a slow tracker: frames pile up
    assert source.dropped > 0
    assert len(seen) + source.dropped == 60
    assert seen == sorted(seen) and seen[-1] == 59  # order kept, the newest frame always processed
    # a file source (not live) never drops, whatever the budget
    source = CaptureSource(FakeCamera(count=10), "file", live=False, max_latency_ms=5)
    assert len([f for f, _ in source.frames()]) == 10 and source.dropped == 0
