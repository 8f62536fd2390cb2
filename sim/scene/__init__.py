"""The built-in default scene: a synthetic Lacus Mortis-like lunar site (truth terrain, rocks,
hazards) and its orbital image. ``generate_scene()`` gives the default scene (seed 0)."""

from sim.scene.craters import CRATER_DTYPE, CraterParams
from sim.scene.generate import (
    AlbedoParams,
    Hazard,
    Scene,
    SceneParams,
    generate_scene,
    pit_center_px,
    viable_lz_fraction,
)
from sim.scene.io import load_scene, save_scene
from sim.scene.pit import PitParams, PitTruth
from sim.scene.render import cast_shadow, render_orbital, render_surface
from sim.scene.rocks import ROCK_DTYPE, RockParams
from sim.scene.sfd import GolombekRappRocks, SizeFrequency, TraskEquilibrium, VIPEREnvSpec
from sim.scene.terrain import MoundParams, TerrainParams

__all__ = [
    "CRATER_DTYPE",
    "ROCK_DTYPE",
    "AlbedoParams",
    "CraterParams",
    "GolombekRappRocks",
    "Hazard",
    "MoundParams",
    "PitParams",
    "PitTruth",
    "RockParams",
    "Scene",
    "SceneParams",
    "SizeFrequency",
    "TerrainParams",
    "TraskEquilibrium",
    "VIPEREnvSpec",
    "cast_shadow",
    "generate_scene",
    "load_scene",
    "pit_center_px",
    "render_orbital",
    "render_surface",
    "save_scene",
    "viable_lz_fraction",
]
