"""An enhancer refuses, in one line and before computing, an image whose measured memory need
exceeds the bound (``TOOLKIT_MEMORY_LIMIT`` / ``toolkit enhance --memory-limit``)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from toolkit.cli import main
from toolkit.core.errors import ToolkitError
from toolkit.core.memory import MEMORY_VARIABLE, memory_bound, physical_memory
from toolkit.core.registry import ENHANCERS, create_enhancer


def test_every_enhancer_that_computes_states_its_measured_need():
    for entry in ENHANCERS.in_declared_order():
        factory = entry.factory
        if isinstance(factory, type) and getattr(factory, "changes_pixels", False):
            assert factory.peak_bytes_per_pixel > 0, entry.name


def test_bound_defaults_to_most_of_the_memory_and_reads_the_variable(monkeypatch):
    monkeypatch.delenv(MEMORY_VARIABLE, raising=False)
    assert memory_bound() == int(0.8 * physical_memory()) > 0
    monkeypatch.setenv(MEMORY_VARIABLE, "0.5")
    assert memory_bound() == 2 ** 29
    for bad in ("0", "-1", "abc", "nan", "inf"):
        monkeypatch.setenv(MEMORY_VARIABLE, bad)
        with pytest.raises(ToolkitError, match=MEMORY_VARIABLE):
            memory_bound()


def test_an_image_over_the_bound_is_refused_before_computing(monkeypatch):
    lime = create_enhancer("lime")
    monkeypatch.setattr(type(lime), "enhance", lambda self, bgr: pytest.fail("computed"))
    monkeypatch.setenv(MEMORY_VARIABLE, "0.001")  # 1 MiB: 200 B/px × 100² = 2 MB does not fit
    with pytest.raises(ToolkitError, match=r"lime: a 100×100 image needs about 2 MiB .* over the bound of 1 MiB"):
        lime(np.zeros((100, 100, 3), np.uint8))


def test_bounded_maps_need_less_than_full_resolution():
    full, bounded = create_enhancer("darklighter", map_size=0), create_enhancer("darklighter", map_size=320)
    assert full.memory_need(1080, 1920) == 670 * 1080 * 1920
    assert bounded.memory_need(1080, 1920) < full.memory_need(1080, 1920) / 10
    assert bounded.memory_need(180, 320) == full.memory_need(180, 320)  # within the bound: the same net


def test_enhance_refuses_in_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(MEMORY_VARIABLE, "1000")  # recorded, so restored after the command sets it
    source, out = tmp_path / "in", tmp_path / "out"
    source.mkdir()
    cv2.imwrite(str(source / "a.png"), np.full((200, 300, 3), 20, np.uint8))
    code = main(["enhance", "--enhancer", "darklighter", "--memory-limit", "0.01", "--out", str(out), str(source)])
    assert code == 2 and not (out / "a.png").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "darklighter: a 300×200 image needs about 38 MiB (670 bytes per pixel" in err[0]
    assert main(["enhance", "--enhancer", "darklighter", "--memory-limit", "-1", "--out", str(out), str(source)]) == 2
