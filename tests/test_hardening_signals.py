"""Stop signals on real ``rover-mission`` processes (issue 11, item 3): SIGTERM is handled
like Ctrl-C (verdict ``interrupted``, report.json and the replay written, temporary files
removed, exit 130) at any stage; a campaign stopped by SIGTERM or killed by SIGKILL resumes
without duplicates."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from bad_inputs.world import make_world

_SCRIPT = Path(sys.executable).parent / "rover-mission"  # the installed console script
CLI = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "sim.cli"]
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    return make_world(tmp_path_factory.mktemp("world"))


def _start(argv: list[str], cwd: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([*CLI, *argv], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _wait_for(proc: subprocess.Popen, needle: str, timeout_s: float = 600.0) -> list[str]:
    """Read stdout lines until one holds ``needle``; returns the lines read."""
    seen: list[str] = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        line = proc.stdout.readline()
        if not line:
            break
        seen.append(line)
        if needle in line:
            return seen
    proc.kill()
    raise AssertionError(f"never saw {needle!r}; stdout:\n{''.join(seen)[-2000:]}\n"
                         f"stderr:\n{proc.stderr.read()[-2000:]}")


def _hidden(folder: Path) -> list[Path]:
    """Temporary files (atomic writes are hidden) and lock files left behind."""
    return list(folder.rglob(".*"))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_mid_drive_reports_interrupted(world, tmp_path, sig):
    out = tmp_path / "run"
    proc = _start(["run", str(world.scene_a / "image.png"), "--mpp", "1", "--config",
                   str(world.config), "--dem", str(world.scene_a / "elevation.tif"),
                   "--sun-elevation", "30", "--hidden-rocks", "1", "--out", str(out)],
                  tmp_path)
    _wait_for(proc, "odometer")  # the first progress line of the drive
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, (proc.returncode, stderr[-2000:])
    assert "Traceback" not in stderr
    report = json.loads((out / "report.json").read_text())  # valid JSON, whole
    assert report["verdict"] == "interrupted"
    assert sig.name in json.dumps(report) or sig == signal.SIGINT
    assert (out / "plan.json").is_file() and (out / "mission.rrd").stat().st_size > 0
    assert (out / "track.npz").is_file()
    assert _hidden(out) == []  # no temporary file, the lock released


def test_sigterm_while_planning_exits_130(world, tmp_path):
    out = tmp_path / "plan"
    proc = _start(["run", str(world.scene_a / "image.png"), "--mpp", "1", "--config",
                   str(world.config), "--dem", str(world.scene_a / "elevation.tif"),
                   "--out", str(out)], tmp_path)
    _wait_for(proc, "planning:")
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, (proc.returncode, stderr[-2000:])
    assert "Traceback" not in stderr and "interrupted" in stderr
    assert _hidden(out) == []


CAMPAIGN = ["campaign", "--workers", "0", "--extent-m", "512", "--requirement-m", "50",
            "--band", "60,110", "--candidates", "2000", "--scene-seeds", "3", "--draws", "3",
            "--hidden-rocks", "1", "--flush-every", "1", "--no-progress"]


def _parts(out: Path) -> int:
    return len(list((out / "parts").glob("part-*.parquet"))) if (out / "parts").is_dir() \
        else 0


def _wait_for_part(proc: subprocess.Popen, out: Path, more_than: int,
                   timeout_s: float = 600.0) -> None:
    t0 = time.monotonic()
    while _parts(out) <= more_than:
        assert proc.poll() is None, proc.stderr.read()[-2000:]
        assert time.monotonic() - t0 < timeout_s, "no row written in time"
        time.sleep(0.2)


def test_campaign_sigterm_then_sigkill_then_resume_without_duplicates(tmp_path):
    out = tmp_path / "c"
    argv = [*CAMPAIGN, "--out", str(out)]
    # 1. SIGTERM after the first row: exit 130, the summary written, no temporary file.
    proc = _start(argv, tmp_path)
    _wait_for_part(proc, out, 0)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, stderr[-2000:]
    assert "Traceback" not in stderr
    json.loads((out / "summary.json").read_text())
    assert _hidden(out) == []
    done = len(pq.read_table(out / "results.parquet", columns=["key"]))
    assert 1 <= done < 3
    # 2. SIGKILL after one more row: nothing cleans up (its lock stays behind).
    proc = _start(argv, tmp_path)
    _wait_for_part(proc, out, 0)
    proc.kill()
    proc.communicate(timeout=60)
    # 3. Resume: the dead holder's lock is taken over; every task once.
    proc = _start(argv, tmp_path)
    _, stderr = proc.communicate(timeout=900)
    assert proc.returncode == 0, stderr[-2000:]
    keys = pq.read_table(out / "results.parquet", columns=["key"])["key"].to_pylist()
    assert len(keys) == 3 and len(set(keys)) == 3
    assert _hidden(out) == []
