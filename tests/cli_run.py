"""Helpers of the tests that run ``rover-mission`` as a user does, in its own process, on one
small mission (a 640 m scene, a 120 m requirement)."""

from __future__ import annotations

import sys
from pathlib import Path

from sim.cli import main as cli

# Keys whose values are wall-clock measurements: they differ between any two runs.
TIMING_KEYS = {"timings_s", "wall_time_s", "real_time_factor", "setup_wall_s", "wall_s"}
SMALL_TOML = ("requirement_m = 120.0\nlength_margin_m = 5.0\n"
              "[band]\ninner_m = 80.0\nouter_m = 180.0\ncandidates = 2000\n")


def command() -> list[str]:
    """The installed console script beside this interpreter, else the same entry point."""
    script = Path(sys.executable).with_name("rover-mission")
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-c", "import sys; from sim.cli import main; sys.exit(main())"]


def small_run_args(scene: Path, cfg: Path, out: Path) -> list[str]:
    return ["run", str(scene / "image.png"), "--mpp", "1.0", "--config", str(cfg),
            "--sun-elevation", "40", "--sun-azimuth", "125", "--hidden-rocks", "1",
            "--no-replay", "--out", str(out)]


def make_small_scene(root: Path) -> tuple[Path, Path]:
    scene, cfg = root / "scene", root / "small.toml"
    cfg.write_text(SMALL_TOML)
    assert cli(["scene", "--seed", "2", "--extent", "640", "--sun-elevation", "40",
                "--out", str(scene)]) == 0
    return scene, cfg


def without_timings(v):
    if isinstance(v, dict):
        return {k: without_timings(x) for k, x in v.items() if k not in TIMING_KEYS}
    if isinstance(v, list):
        return [without_timings(x) for x in v]
    return v
