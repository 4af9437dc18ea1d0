"""Shared fixtures: the read-only reference data in ``../shared`` and an isolated cache.

With ``REQUIRE_SHARED=1`` (CI) a test that needs ``../shared`` fails when it is missing instead of
being skipped.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def shared_path(*parts: str) -> Path:
    path = SHARED.joinpath(*parts)
    if not path.exists():
        message = f"reference data not found: {path}"
        if os.environ.get("REQUIRE_SHARED") == "1":
            pytest.fail(message + " (REQUIRE_SHARED=1)")
        pytest.skip(message)
    return path


@pytest.fixture
def uav123_mini() -> Path:
    return shared_path("data", "uav123_mini")


@pytest.fixture(scope="session")
def real_night() -> dict:
    """Brightness and noise of the real UAVDark135 person11 night frames: the camera model's targets."""
    import cv2

    from datasets.camera import frame_statistics

    frames = sorted(shared_path("data", "uavdark135_person11").glob("*.jpg"))
    stats = [frame_statistics(cv2.imread(str(p))) for p in frames[::4]]
    means = [s.mean for s in stats]
    return {"mean": sum(means) / len(means), "mean_min": min(means), "mean_max": max(means),
            "noise": sum(s.noise for s in stats) / len(stats)}


@pytest.fixture(scope="session", autouse=True)
def _isolated_cache(tmp_path_factory):
    """Generated data goes to a per-session cache unless the caller chose one (keeps ~/.cache clean)."""
    if "TOOLKIT_CACHE" not in os.environ:
        os.environ["TOOLKIT_CACHE"] = str(tmp_path_factory.mktemp("toolkit-cache"))
    yield
