"""What the experiment runs: the 15 conditions (renderings of one scene), the SA seeds, the
mission, the arms, and where the real labelled image lives."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planner.config import GoalConfig, MissionConfig, TerrainConfig
from planner.core.errors import InputError
from planner.core.illumination import DEFAULT_SUN_AZIMUTH_DEG

REPO = Path(__file__).resolve().parents[3]
REAL_SUBDIR = Path("data", "real", "mars-nanedi-hrsc")
REAL_MPP = 12.5  # SOURCE.md: about 12.5 m/px


def shared_real_dir() -> Path:
    """The real labelled image's folder: under ``$ROVER_MISSION_SHARED`` if set, else in the
    first ``shared/`` beside the checkout or beside one of its parents (a worktree sits a
    level or two below); the one beside the checkout if none holds it."""
    env = os.environ.get("ROVER_MISSION_SHARED")
    if env:
        return Path(env) / REAL_SUBDIR
    for root in REPO.parents:
        if (root / "shared" / REAL_SUBDIR / "image.png").is_file():
            return root / "shared" / REAL_SUBDIR
    return REPO.parent / "shared" / REAL_SUBDIR


REAL_DIR = shared_real_dir()

OBJECTIVES = ("deviation", "at-least")
METHODS = ("sa", "exhaustive", "field")
ARMS = ("detected", "truth")
FIG5_ITERATIONS = (1, 10, 100)


@dataclass(frozen=True)
class Condition:
    """One rendering of the scene. Angles in degrees (azimuth clockwise from north)."""

    name: str
    family: str  # "elevation", "azimuth", "off-nadir" or "resolution"
    sun_elevation_deg: float
    sun_azimuth_deg: float = DEFAULT_SUN_AZIMUTH_DEG
    off_nadir_deg: float = 0.0
    view_azimuth_deg: float = 0.0
    mpp: float = 1.0




def _c(name: str, family: str, elev: float, az: float = DEFAULT_SUN_AZIMUTH_DEG,
       off: float = 0.0, vaz: float = 0.0, mpp: float = 1.0) -> Condition:
    return Condition(name, family, elev, az, off, vaz, mpp)


# 15 images: 7 sun elevations (morning sun at 45 N), 3 more azimuths, 3 off-nadir looks,
# 2 at half the resolution (the scene regenerated at 2 m/px, same seed).
DEFAULT_CONDITIONS: tuple[Condition, ...] = (
    _c("sun 10", "elevation", 10), _c("sun 15", "elevation", 15), _c("sun 20", "elevation", 20),
    _c("sun 30", "elevation", 30), _c("sun 45", "elevation", 45), _c("sun 60", "elevation", 60),
    _c("sun 75", "elevation", 75),
    _c("sun 30 az 45", "azimuth", 30, 45), _c("sun 30 az 215", "azimuth", 30, 215),
    _c("sun 30 az 305", "azimuth", 30, 305),
    _c("off-nadir 10 look 0", "off-nadir", 30, 125, 10, 0),
    _c("off-nadir 20 look 90", "off-nadir", 30, 125, 20, 90),
    _c("off-nadir 30 look 225", "off-nadir", 30, 125, 30, 225),
    _c("2 m/px sun 30", "resolution", 30, mpp=2.0), _c("2 m/px sun 15", "resolution", 15, mpp=2.0),
)


@dataclass(frozen=True)
class ExperimentConfig:
    """What to run. ``mission`` gives requirement, band, footprints and the SA schedule (its
    ``objective`` and ``optimizer`` are set per method here)."""

    conditions: tuple[Condition, ...] = DEFAULT_CONDITIONS
    sa_runs: int = 3
    scene_seed: int = 0
    extent_m: float = 2560.0
    candidate_seed: int = 0  # LZ candidates: fixed per image, shared by every optimiser
    sa_seed0: int = 0  # SA seed of image i, run k: sa_seed0 + 1000 i + k
    # The paper's mission: the hazard map alone (no terrain layers) and the nearest rim cell as
    # the goal, so Table I compares like with like.
    mission: MissionConfig = field(default_factory=lambda: paper_mission())
    truth_map: bool = True  # also run the optimisers on the truth hazard map
    simulate: bool = True
    sim_objectives: tuple[str, ...] = ("deviation", "at-least")
    sim_runs: int | None = None  # simulate only the first N SA runs of each image (None: all)
    hidden_rocks: int = 3
    workers: int = 2
    real_image_dir: Path | None = REAL_DIR
    fig_condition: int = 3  # the image shown in Figs. 5-6 (sun 30 deg, the default view)
    label: str = "full"

    def __post_init__(self) -> None:
        if not self.conditions:
            raise InputError("experiment: need at least one condition")
        if self.sa_runs < 1:
            raise InputError(f"experiment: sa_runs must be >= 1, got {self.sa_runs}")
        if self.workers < 1:
            raise InputError(f"--workers: expected >= 1, got {self.workers}")
        bad = [o for o in self.sim_objectives if o not in OBJECTIVES]
        if bad:
            raise InputError(f"--sim-objectives: unknown {bad}; expected from {OBJECTIVES}")
        if self.sim_runs is not None and self.sim_runs < 0:
            raise InputError(f"--sim-runs: expected >= 0, got {self.sim_runs}")
        if not 0 <= self.fig_condition < len(self.conditions):
            raise InputError(f"experiment: fig_condition {self.fig_condition} is not one of the "
                             f"{len(self.conditions)} conditions")

    def sa_seed(self, image: int, run: int) -> int:
        return self.sa_seed0 + 1000 * image + run


def paper_mission(**changes: Any) -> MissionConfig:
    """The paper's planning problem: terrain layers off, goal = the nearest rim cell, plans
    aimed 5 m over the requirement (as Table I was first measured)."""
    base: dict[str, Any] = {"terrain": TerrainConfig(source="none"),
                            "goal": GoalConfig(mode="nearest-rim"), "length_margin_m": 5.0}
    base.update(changes)
    return MissionConfig(**base)


def small_config(**changes: Any) -> ExperimentConfig:
    """The reduced experiment (tests, quick looks): 2 images x 2 SA seeds on a 1280 m scene
    with the mission scaled to it (300 m requirement, 150-450 m band, 2,000 candidates)."""
    m = paper_mission(requirement_m=300.0)
    m = m.replace(band=dataclasses.replace(m.band, inner_m=150.0, outer_m=450.0,
                                           candidates=2000))
    base = dict(conditions=(DEFAULT_CONDITIONS[3], DEFAULT_CONDITIONS[1]), sa_runs=2,
                extent_m=1280.0, mission=m, fig_condition=0, label="small")
    base.update(changes)
    return ExperimentConfig(**base)

