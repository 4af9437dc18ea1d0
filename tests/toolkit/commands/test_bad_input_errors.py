"""The bad-input probe (issue: correctness pass), as a table: one row per hostile input or fault, each
run through the command a user types, each expected to end in a one-line error (exit 2, or exit 1
with the failed job listed for ``run``) that names what is wrong, never a traceback, and never to
lose an input. Extend the table when a new probe finds a case.

Rows are ``(id, build, argv, exit code, text the error must hold)``: ``build(tmp)`` writes the
hostile files under ``tmp`` and returns a dict of names substituted into ``argv`` (``{tiny}``, ...);
its ``tag`` (enhancer, tag, file) gives an enhancer that tag for the test.
The run-side rows (paths outside the output folder, resume with another configuration, locks, Ray
cache, killed workers) are in ``tests/toolkit/run/test_names_folders_and_signals.py``.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from tests.conftest import shared_path
from toolkit.cli import main

FRAMES = 6


def tiny_dataset(root: Path, frame_bytes=None, gt: str | None = None) -> Path:
    """A 6-frame sequence ``s1`` in the data_seq/ + anno/ layout (uavdark135), 160×120 real UAV frames."""
    source = sorted(shared_path("data", "uav123_mini", "data_seq", "boat5").glob("*.jpg"))[:FRAMES]
    (root / "data_seq" / "s1").mkdir(parents=True)
    (root / "anno").mkdir()
    for i, path in enumerate(source, start=1):
        frame = cv2.resize(cv2.imread(str(path)), (160, 120), interpolation=cv2.INTER_AREA)
        data = cv2.imencode(".jpg", frame)[1].tobytes()
        if frame_bytes is not None:
            data = frame_bytes(i, data, frame)
        (root / "data_seq" / "s1" / f"{i:06d}.jpg").write_bytes(data)
    (root / "anno" / "s1.txt").write_text(gt if gt is not None else "60,40,30,20\n" * FRAMES)
    return root


def truncated_frame(i, data, frame):
    return data[: len(data) // 2] if i == 4 else data


def resized_frame(i, data, frame):
    return cv2.imencode(".jpg", cv2.resize(frame, (150, 120)))[1].tobytes() if i == 3 else data


def _state_dict(name: str) -> dict:
    files = {"darklighter": ("darklighter", "official_Epoch193.pth"), "zerodce": ("zerodce", "official_Epoch99.pth")}
    return torch.load(shared_path("reference", *files[name]), map_location="cpu", weights_only=True)


def weights_file(tmp: Path, change, only_first: bool = False) -> dict:
    state = _state_dict("darklighter")
    state = {k: change(v) if (i == 0 or not only_first) else v for i, (k, v) in enumerate(state.items())}
    torch.save(state, tmp / "w.pth")
    return {"weights": tmp / "w.pth"}


def one_inf(state_value):
    value = state_value.clone()
    value.view(-1)[0] = float("inf")
    return value


class Payload:
    """A pickle that would create a marker file when unpickled by a non-weights-only load."""

    marker = ""

    def __reduce__(self):
        return (os.makedirs, (self.marker,))


def pickled_payload(tmp: Path) -> dict:
    Payload.marker = str(tmp / "PAYLOAD_RAN")
    state = dict(_state_dict("darklighter"))
    state["payload"] = Payload()
    torch.save(state, tmp / "evil.pth")
    return {"weights": tmp / "evil.pth", "marker": tmp / "PAYLOAD_RAN"}


def with_tag(monkeypatch, enhancer: str, tag: str, weights: Path) -> None:
    """Enhancer ``enhancer`` gets (or has replaced) tag ``tag`` naming ``weights``, for this test only."""
    from toolkit.core.registry import ENHANCERS, Tag

    monkeypatch.setitem(ENHANCERS.get(enhancer).tags, tag, Tag({"weights": weights}))


def night_png(tmp: Path) -> dict:
    folder = tmp / "night"
    folder.mkdir()
    shutil.copy(shared_path("data", "lime_lowlight", "1.png"), folder / "a.png")
    return {"night": folder}


def truncated_png(tmp: Path) -> dict:
    folder = tmp / "night"
    folder.mkdir()
    data = (shared_path("data", "lime_lowlight", "1.png")).read_bytes()
    (folder / "a.png").write_bytes(data[: len(data) * 2 // 3])
    return {"night": folder}


def train_checkpoint(tmp: Path, content) -> dict:
    images = tmp / "images"
    images.mkdir()
    shutil.copy(shared_path("data", "lime_lowlight", "1.png"), images / "a.png")
    out = tmp / "w.pth"
    if content is not None:
        (tmp / "w.pth.ckpt").write_bytes(content(tmp))
    return {"images": images, "out": out}


def torch_bytes(obj):
    import io

    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return buffer.getvalue()


TRAIN = ["train", "zerodce", "--images", "{images}", "--out", "{out}", "--steps", "2", "--batch", "1",
         "--crop", "32", "--resume", "--no-progress"]
EVAL = ["eval", "--dataset", "uavdark135", "--root", "{tiny}", "--results", "{tiny}/runs"]
RUN = ["run", "--dataset", "uavdark135", "--root", "{tiny}", "--results", "{tmp}/runs", "--tracker", "kcf",
       "--no-progress"]


def with_result(root: Path, gt: str, convention_rows: str | None = None) -> dict:
    tiny_dataset(root / "data", gt=gt)
    run = root / "data" / "runs" / "kcf_identity"
    run.mkdir(parents=True)
    (run / "s1.txt").write_text(convention_rows or "60,40,30,20\n" * FRAMES)
    return {"tiny": root / "data"}


CASES = [
    # frames: OpenCV decodes truncated files grey with a warning only; a frame of another size
    ("run: truncated JPEG frame", lambda t: {"tiny": tiny_dataset(t / "d", truncated_frame)}, RUN, 2,
     "000004.jpg: cannot read image: truncated JPEG"),
    ("run: frame of another size", lambda t: {"tiny": tiny_dataset(t / "d", resized_frame)}, RUN, 2,
     "000003.jpg: frame is 150×120 but the first frame of sequence s1 is 160×120"),
    ("track: truncated JPEG frame", lambda t: {"tiny": tiny_dataset(t / "d", truncated_frame)},
     ["track", "--video", "{tiny}/data_seq/s1", "--tracker", "kcf", "--init", "60,40,30,20", "--out", "{tmp}/t",
      "--no-video"], 2, "000004.jpg: cannot read image: truncated JPEG"),
    ("darken: truncated JPEG frame", lambda t: {"tiny": tiny_dataset(t / "d", truncated_frame)},
     ["darken", "--dataset", "uavdark135", "--root", "{tiny}", "--out", "{tmp}/dark", "--no-progress"], 2,
     "000004.jpg: cannot read image: truncated JPEG"),
    ("enhance: truncated PNG", truncated_png, ["enhance", "--enhancer", "identity", "--out", "{tmp}/o", "{night}"], 2,
     "a.png: cannot read image: truncated PNG"),
    # weights: non-finite or non-float tensors gave black images silently, or a traceback
    ("weights: all NaN", lambda t: weights_file(t, lambda v: torch.full_like(v, float("nan"))),
     ["enhance", "--enhancer", "darklighter", "--enhancer-weights", "{weights}", "--out", "{tmp}/o", "{png}"], 2,
     "w.pth: weights hold NaN or inf values in 14 tensor(s)"),
    ("weights: one inf", lambda t: weights_file(t, one_inf, only_first=True),
     ["enhance", "--enhancer", "darklighter", "--enhancer-weights", "{weights}", "--out", "{tmp}/o", "{png}"], 2,
     "weights hold NaN or inf values in 1 tensor(s), first e_conv1.weight"),
    ("weights: integer", lambda t: weights_file(t, lambda v: v.to(torch.int32)),
     ["enhance", "--enhancer", "darklighter", "--enhancer-weights", "{weights}", "--out", "{tmp}/o", "{png}"], 2,
     "weights must be floating point, but e_conv1.weight is int32"),
    ("weights: bool", lambda t: weights_file(t, lambda v: v.bool()),
     ["run", "--tracker", "kcf", "--mode", "frame", "--enhancer", "darklighter", "--enhancer-weights", "{weights}",
      "--dataset", "rendered", "--results", "{tmp}/runs", "--no-progress"], 2, "is bool"),
    ("weights: complex", lambda t: weights_file(t, lambda v: v.to(torch.complex64)),
     ["export", "--enhancer", "darklighter", "--enhancer-weights", "{weights}", "--out", "{tmp}/x.onnx"], 2,
     "is complex64"),
    ("weights: a folder where a file is expected", lambda t: {"weights": t},
     ["enhance", "--enhancer", "darklighter", "--enhancer-weights", "{weights}", "--out", "{tmp}/o", "{png}"], 2,
     "is a folder, not a torch weights file"),
    ("nanotrack: backbone and head swapped", lambda t: swapped_nanotrack(t),
     ["run", "--tracker", "nanotrack", "--tracker-weights", "{models}", "--dataset", "rendered", "--results", "{tmp}/r",
      "--no-progress"], 2, "not the NanoTrack v2 backbone (inputs input1, input2; expected input): are the two files"),
    # named weights (tags): a tag whose file is missing is an error naming it, never other weights
    ("weights: a tag names no file (it fell back to other weights)",
     lambda t: {"tag": ("darklighter", "gone", t / "no-such.pth")},
     ["enhance", "--enhancer", "darklighter.gone", "--out", "{tmp}/o", "{png}"], 2,
     "no-such.pth: enhancer darklighter.gone: weights file not found"),
    ("weights: the default tag's file is missing (a bare name fell back to another tag)",
     lambda t: {"tag": ("zerodce", "authors", t / "gone.pth")},
     ["run", "--tracker", "kcf", "--mode", "frame", "--enhancer", "zerodce", "--dataset", "rendered", "--results",
      "{tmp}/runs", "--no-progress"], 2, "gone.pth: enhancer zerodce.authors: weights file not found"),
    ("weights: an unknown tag", lambda t: {},
     ["enhance", "--enhancer", "darklighter.nosuch", "--out", "{tmp}/o", "{png}"], 2,
     "enhancer darklighter has no tag 'nosuch' (its tags: darklighter.authors, darklighter.synthdark_s350)"),
    ("weights: a tag and a weights file", lambda t: {},
     ["run", "--tracker", "kcf", "--enhancer", "darklighter.authors", "--enhancer-weights", "{png}", "--dataset",
      "rendered", "--results", "{tmp}/runs", "--no-progress"], 2,
     "enhancer darklighter.authors names its weights by its tag: give the tag or a weights file, not both"),
    ("tracker: a tag's parameter given again", lambda t: {},
     ["run", "--tracker", "nanotrack.opencv", "--tracker-param", "preset=authors", "--dataset", "rendered",
      "--results", "{tmp}/runs", "--no-progress"], 2,
     "tracker nanotrack.opencv already sets preset: give the tag or --tracker-param preset, not both"),
    # initial boxes that OpenCV asserts on, or that track nothing
    ("track: init box outside the frame", lambda t: {"tiny": tiny_dataset(t / "d")},
     ["track", "--video", "{tiny}/data_seq/s1", "--tracker", "csrt", "--init", "500,400,20,20", "--out", "{tmp}/t",
      "--no-video"], 2, "box 500,400,20,20 lies outside the 160×120 frame"),
    ("track: huge init box", lambda t: {"tiny": tiny_dataset(t / "d")},
     ["track", "--video", "{tiny}/data_seq/s1", "--tracker", "kcf", "--init", "0,0,1e12,1e12", "--out", "{tmp}/t",
      "--no-video"], 2, "is more than twice the size of the 160×120 frame"),
    ("run: GT's first box outside the frame, nanotrack", lambda t: {"tiny": tiny_dataset(t / "d", gt="900,900,10,10\n" * FRAMES)},
     ["run", "--dataset", "uavdark135", "--root", "{tiny}", "--results", "{tmp}/runs", "--tracker", "nanotrack",
      "--no-progress"], 2, "initial box 900,900,10,10 lies outside the 160×120 frame"),
    # train --resume on damaged checkpoints
    ("train --resume: truncated checkpoint",
     lambda t: train_checkpoint(t, lambda tt: torch_bytes({"format": 1, "model": {}})[:50]), TRAIN, 2,
     "w.pth.ckpt: not a training checkpoint (RuntimeError: empty, truncated or another format); delete it"),
    ("train --resume: empty checkpoint", lambda t: train_checkpoint(t, lambda tt: b""), TRAIN, 2,
     "w.pth.ckpt: not a training checkpoint"),
    ("train --resume: garbage", lambda t: train_checkpoint(t, lambda tt: np.random.default_rng(0).bytes(300)), TRAIN, 2,
     "w.pth.ckpt: not a training checkpoint"),
    ("train --resume: a list, not a checkpoint", lambda t: train_checkpoint(t, lambda tt: torch_bytes([1, 2])), TRAIN, 2,
     "w.pth.ckpt: not a training checkpoint of this toolkit"),
    # ground truth and evaluation
    ("eval: inf in ground truth", lambda t: with_result(t, "60,40,30,20\n" * 3 + "inf,40,30,20\n" + "60,40,30,20\n" * 2),
     EVAL, 2, "anno/s1.txt:4: value 1 is infinite"),
    ("eval: empty field in ground truth", lambda t: with_result(t, "60,40,30,20\n562,,126,20,23\n" + "60,40,30,20\n" * 4),
     EVAL, 2, "anno/s1.txt:2: empty field"),
    ("eval: empty ground-truth file", lambda t: with_result(t, ""), EVAL, 2, "anno/s1.txt: empty ground-truth file"),
    ("eval: result for a sequence without annotation", lambda t: orphan_result(t), EVAL, 2,
     "run kcf_identity has a result for sequence s2, which dataset uavdark135 does not have"),
    ("load: frames without annotation", lambda t: orphan_frames(t), EVAL, 2,
     "sequence s2 has frames in data_seq/ but no anno/s2.txt"),
    ("eval got10k: all-NaN ground truth", lambda t: with_result(t, "nan,nan,nan,nan\n" * FRAMES),
     EVAL + ["--convention", "got10k"], 2, "sequence s1 has no ground-truth frame the got10k convention can score"),
    # enhance must never write over its inputs
    ("enhance: --out is the input folder", night_png,
     ["enhance", "--enhancer", "identity", "--out", "{night}", "{night}"], 2, "--out would write over the inputs"),
    ("enhance: --out holds an input file", night_png,
     ["enhance", "--enhancer", "identity", "--out", "{night}", "{night}/a.png"], 2, "--out would write over the inputs"),
]


def swapped_nanotrack(tmp: Path) -> dict:
    models = tmp / "swapped"
    models.mkdir()
    shipped = shared_path("reference", "nanotrack")
    shutil.copy(shipped / "nanotrack_backbone_sim.onnx", models / "nanotrack_head_sim.onnx")
    shutil.copy(shipped / "nanotrack_head_sim.onnx", models / "nanotrack_backbone_sim.onnx")
    return {"models": models}


def orphan_result(tmp: Path) -> dict:
    names = with_result(tmp, "60,40,30,20\n" * FRAMES)
    (names["tiny"] / "runs" / "kcf_identity" / "s2.txt").write_text("1,1,1,1\n")
    return names


def orphan_frames(tmp: Path) -> dict:
    names = with_result(tmp, "60,40,30,20\n" * FRAMES)
    (names["tiny"] / "data_seq" / "s2").mkdir()
    return names


@pytest.mark.parametrize("build, argv, code, expected", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_probe(build, argv, code, expected, tmp_path, capsys, monkeypatch):
    names = {"tmp": tmp_path, "png": shared_path("data", "lime_lowlight", "1.png"), **build(tmp_path)}
    night = names.get("night")
    before = {p: p.read_bytes() for p in night.iterdir()} if night else {}
    monkeypatch.delenv("TOOLKIT_DEBUG", raising=False)
    if "tag" in names:
        with_tag(monkeypatch, *names["tag"])
    assert main([a.format(**names) for a in argv]) == code
    err = capsys.readouterr().err
    assert expected in err, err[-800:]
    assert "Traceback" not in err
    if code == 2:
        assert err.count("\n") == 1, err  # one line
    for path, data in before.items():  # no input lost or changed
        assert path.read_bytes() == data


LOAD_PATHS = [
    ["enhance", "--enhancer", "darklighter", "--enhancer-weights", "{weights}", "--out", "{tmp}/o", "{png}"],
    ["run", "--tracker", "kcf", "--mode", "frame", "--enhancer", "darklighter", "--enhancer-weights", "{weights}",
     "--dataset", "rendered", "--results", "{tmp}/runs", "--no-progress"],
    ["export", "--enhancer", "darklighter", "--enhancer-weights", "{weights}", "--out", "{tmp}/x.onnx"],
    ["train", "darklighter", "--images", "{png}", "--out", "{tmp}/t.pth", "--steps", "1", "--init", "{weights}",
     "--no-progress"],
    ["train", "darklighter", "--images", "{png}", "--out", "{tmp}/t.pth", "--steps", "1", "--vgg-weights",
     "{weights}", "--no-progress"],
    ["tag:darklighter", "enhance", "--enhancer", "darklighter.evil", "--out", "{tmp}/o", "{png}"],
    ["tag:zerodce", "run", "--tracker", "kcf", "--mode", "frame", "--enhancer", "zerodce.evil", "--dataset",
     "rendered", "--results", "{tmp}/runs", "--no-progress"],
]


@pytest.mark.parametrize("argv", LOAD_PATHS, ids=lambda a: " ".join(a[:2]) + (" " + a[3] if a[0] == "train" else ""))
def test_no_load_path_runs_a_pickled_payload(argv, tmp_path, capsys, monkeypatch):
    names = {"tmp": tmp_path, "png": shared_path("data", "lime_lowlight", "1.png"), **pickled_payload(tmp_path)}
    if argv[0].startswith("tag:"):  # a tag of the enhancer naming the file
        with_tag(monkeypatch, argv[0][4:], "evil", names["weights"])
        argv = argv[1:]
    code = main([a.format(**names) for a in argv])
    err = capsys.readouterr().err
    assert not names["marker"].exists(), "the pickled payload ran"
    assert code in (1, 2) and "Traceback" not in err
    assert "weights-only loading never runs" in err


def test_train_resume_with_the_payload_in_the_checkpoint(tmp_path, capsys):
    names = train_checkpoint(tmp_path, lambda t: (pickled_payload(t), (t / "evil.pth").read_bytes())[1])
    assert main([a.format(**names) for a in TRAIN]) == 2
    assert not (tmp_path / "PAYLOAD_RAN").exists()
    assert "weights-only loading never runs" in capsys.readouterr().err


def test_lime_refuses_images_over_its_pixel_limit():
    from enhancers.lime.enhancer import LIME
    from toolkit.core.errors import ToolkitError

    image = np.zeros((30, 40, 3), np.uint8)
    with pytest.raises(ToolkitError, match=r"lime: a 40×30 image is over its limit of 0.001 M pixels"):
        LIME(max_pixels=1000)(image)
    assert LIME(max_pixels=1200)(image).shape == image.shape


def test_every_json_written_is_strict(tmp_path):
    """NaN and inf become null: Python's default writes bare NaN tokens that strict readers refuse."""
    from toolkit.core.io import atomic_write_json

    atomic_write_json(tmp_path / "a.json", {"auc": float("nan"), "curve": [1.0, float("inf")], "n": 3})

    def refuse(token):
        raise ValueError(token)

    assert json.loads((tmp_path / "a.json").read_text(), parse_constant=refuse) == {
        "auc": None, "curve": [1.0, None], "n": 3}
