"""The good inputs the corpus edits: two small scene folders (512 m, seeds 2 and 1), a small
mission config, a plan on scene A's image (image provenance: its SHA-256) and a plan on the
built-in scene A (scene provenance: its parameters). Made once per test session."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from planner.config import BandConfig, LanderConfig, MissionConfig
from planner.mission import plan_mission
from planner.plan_io import image_provenance, save_plan, scene_provenance
from sim.scene import SceneParams, generate_scene, render_orbital
from sim.scene.io import save_scene

SMALL_TOML = ("requirement_m = 100.0\nlength_margin_m = 5.0\n"
              "[band]\ninner_m = 70.0\nouter_m = 180.0\ncandidates = 2000\n")
SMALL = MissionConfig(requirement_m=100.0, lander=LanderConfig(50.0),
                      band=BandConfig(70.0, 180.0, 2000))


@dataclasses.dataclass(frozen=True)
class World:
    root: Path
    scene_a: Path  # seed 2
    scene_b: Path  # seed 1: another world on the same grid
    config: Path
    image_plan: Path  # a plan on scene_a/image.png (image provenance)
    scene_plan: Path  # a plan on the built-in scene of scene_a's parameters


def world_paths(root: Path) -> World:
    """Where ``make_world(root)`` puts everything (nothing is written)."""
    return World(root, root / "scene_a", root / "scene_b", root / "small.toml",
                 root / "image_plan", root / "scene_plan")


def make_world(root: Path) -> World:
    root.mkdir(parents=True, exist_ok=True)
    folders = {}
    for name, seed in (("scene_a", 2), ("scene_b", 1)):
        params = SceneParams(seed=seed, extent_m=512.0)
        scene = generate_scene(params)
        save_scene(scene, root / name, image=render_orbital(scene))
        folders[name] = (root / name, scene)
    config = root / "small.toml"
    config.write_text(SMALL_TOML)
    scene_dir, scene = folders["scene_a"]
    image = render_orbital(scene)
    plan = plan_mission(image, 1.0, SMALL, seed=0, sun_elevation_deg=30.0)
    save_plan(plan, root / "image_plan",
              image_provenance(scene_dir / "image.png", 1.0, "argument"))
    save_plan(plan, root / "scene_plan", scene_provenance(scene.params.to_dict(), 30.0, 125.0))
    return World(root, scene_dir, folders["scene_b"][0], config, root / "image_plan",
                 root / "scene_plan")
