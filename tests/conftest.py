"""Shared test fixtures: the shared data sets (real orbital tiles, MovingAI benchmark).

They are found the one documented way (``sim.datasets``: ``$ROVER_MISSION_SHARED``, else
``shared/`` beside the checkout). Locally a missing data set skips its tests; under CI (the
environment variable ``CI`` set) it fails them, so a CI run never passes by skipping.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from sim.datasets import LRO_NAC, MARS_HRSC, MOVINGAI, shared_root

REPO = Path(__file__).resolve().parents[1]


def shared_or_skip(relative: str) -> Path:
    """The data set's folder; skip (locally) or fail (under CI) when it is absent."""
    path = shared_root() / relative
    if not path.exists():
        msg = (f"shared data set {relative} not found under {shared_root()} (set "
               f"ROVER_MISSION_SHARED or lay shared/ beside the checkout)")
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    return path


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``-n auto``: one worker per core, at most 4: each worker peaks near 1 GB (a default
    scene's detection and drive), and the campaign tests start Dask workers of their own."""
    return max(1, min(4, os.cpu_count() or 1))


@pytest.fixture(scope="session")
def real_dir() -> Path:
    """The real Mars HRSC tile with hand-labelled craters."""
    return shared_or_skip(MARS_HRSC)


@pytest.fixture(scope="session")
def nac_dir() -> Path:
    """Twelve LRO NAC tiles (0.5 m/px) with hand-labelled craters."""
    return shared_or_skip(LRO_NAC)


@pytest.fixture(scope="session")
def movingai_dir() -> Path:
    """The MovingAI grid benchmark (arena and maze512-32-9 with every scenario)."""
    return shared_or_skip(MOVINGAI)


@pytest.fixture(scope="session", autouse=True)
def nothing_left_under_logs():
    """The suite writes only into pytest's temporary folders: a test that leaves an entry
    (an empty run folder of a rejected input, say) under the checkout's ``logs/`` fails the
    run at its end."""
    logs = REPO / "logs"

    def entries() -> set[str]:
        return {p.name for p in logs.iterdir()} if logs.is_dir() else set()

    before = entries()
    yield
    new = sorted(entries() - before)
    assert not new, f"the test run left {new} under {logs.name}/ (write into tmp_path)"
