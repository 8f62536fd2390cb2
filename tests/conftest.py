"""Shared test fixtures: where the real labelled orbital image lives."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def real_image_dir() -> Path | None:
    """``shared/data/real/mars-nanedi-hrsc`` beside the checkout (as CI lays it), or under
    ``$ROVER_MISSION_SHARED``; None when neither exists."""
    roots = [os.environ.get("ROVER_MISSION_SHARED"), REPO.parent / "shared", "/work/shared"]
    for root in roots:
        if root and (Path(root) / "data/real/mars-nanedi-hrsc/image.png").is_file():
            return Path(root) / "data/real/mars-nanedi-hrsc"
    return None


@pytest.fixture(scope="session")
def real_dir() -> Path:
    d = real_image_dir()
    if d is None:
        pytest.skip("the real labelled image (shared/data/real) is not beside this checkout")
    return d
