"""The one place that knows where the read-only reference data lives: ``../shared`` beside the
repository (the authors' checkpoints, goldens and sample sequences)."""

from __future__ import annotations

from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[2]
SHARED = REPOSITORY.parent / "shared"
SHARED_REFERENCE = SHARED / "reference"
SHARED_DATA = SHARED / "data"
