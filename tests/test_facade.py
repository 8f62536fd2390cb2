"""The facade open at every stage: detect_site / site_from_masks -> plan_on_map, the optimiser
registry, the solution space, and detection settings and illumination carried by the config."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from planner.config import BandConfig, LanderConfig, MissionConfig, config_from_dict, load_config
from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.core.illumination import Illumination
from planner.cspace import rover_cspace
from planner.goals import nearest_goals
from planner.mission import (
    detect_site,
    image_terrain,
    plan_mission,
    plan_on_map,
    planning_space,
    site_from_masks,
)
from planner.optimize import registry
from planner.optimize.field import field_optimum
from planner.optimize.result import OptimizerResult
from planner.orbital.hazards import HazardParams, detect_hazards
from sim.scene import SceneParams, generate_scene, render_orbital

SUN = Illumination(30.0, None)


@pytest.fixture(scope="module")
def site():
    scene = generate_scene(SceneParams(extent_m=512.0, mpp=1.0))
    return scene, render_orbital(scene)


def _cfg(**kw) -> MissionConfig:
    return MissionConfig(requirement_m=150.0, lander=LanderConfig(10.0),
                         band=BandConfig(60.0, 200.0, 400), **kw)


def test_plan_mission_is_plan_on_map_of_detect_site(site):
    _, image = site
    whole = plan_mission(image, 1.0, _cfg(), seed=2, sun_elevation_deg=30.0)
    s = detect_site(image, 1.0, SUN, HazardParams())
    # No DTM given and the sun known: plan_mission plans on photoclinometry from the image.
    terrain = image_terrain(image, s, None, _cfg())
    assert terrain is not None and terrain.kind == "photoclinometry"
    parts = plan_on_map(s, _cfg(), seed=2, terrain=terrain)
    assert parts.lz_rc == whole.lz_rc and parts.goal_rc == whole.goal_rc
    np.testing.assert_array_equal(parts.best.path_rc, whole.best.path_rc)
    np.testing.assert_array_equal(parts.hazards.occupancy, whole.hazards.occupancy)
    np.testing.assert_array_equal(parts.terrain.rover_slope_deg, whole.terrain.rover_slope_deg)
    assert parts.notes == whole.notes and whole.notes[0].startswith("terrain: photoclinometry")
    assert set(whole.timings_s) == {"hazards", "pit", "photoclinometry", "terrain", "cspace",
                                    "candidates", "goals", "costmap", "optimize"}
    assert whole.site is not None and whole.site.detected and whole.space is not None
    np.testing.assert_array_equal(s.occupancy, s.hazards.occupancy | s.pit.mask)


def test_illumination_and_detection_settings_flow_into_the_plan(site):
    _, image = site
    cfg = _cfg(illumination=Illumination(45.0, 100.0), hazards=HazardParams(min_diameter_m=6.0))
    plan = plan_mission(image, 1.0, cfg, sun_elevation_deg=30.0)  # the caller's elevation wins
    assert plan.config.illumination == Illumination(30.0, 100.0)
    assert plan.hazards.params.sun_elevation_deg == 30.0
    assert plan.hazards.params.sun_azimuth_deg == 100.0 == plan.hazards.sun_azimuth_deg
    assert plan.config.hazards == HazardParams(min_diameter_m=6.0)  # the sun lives apart
    assert plan.sun_elevation_deg == 30.0
    # the settings are those detection ran with: fewer, larger hazards than the default
    default = detect_hazards(image, 1.0, HazardParams(sun_elevation_deg=30.0,
                                                      sun_azimuth_deg=100.0))
    assert len(plan.hazards.regions) < len(default.regions)
    doc = plan.to_dict()
    assert doc["config"]["hazards"]["min_diameter_m"] == 6.0
    assert doc["config"]["illumination"] == {"sun_elevation_deg": 30.0, "sun_azimuth_deg": 100.0}
    assert config_from_dict(json.loads(json.dumps(doc["config"]))) == plan.config


def test_detect_site_illumination_replaces_the_params_sun(site):
    _, image = site
    own = detect_site(image, 1.0, None, HazardParams(sun_elevation_deg=20.0))
    assert own.illumination == Illumination(20.0, None)
    assert own.hazards.params.sun_elevation_deg == 20.0
    given = detect_site(image, 1.0, Illumination(40.0, 90.0), HazardParams(sun_elevation_deg=20.0))
    assert given.hazards.params.sun_elevation_deg == 40.0
    assert given.hazards.sun_azimuth_deg == 90.0
    for bad, match in (((np.zeros((0, 5), np.uint8), 1.0), "non-empty"),
                       ((image, float("inf")), "mpp"), ((image, "1"), "mpp")):
        with pytest.raises(InputError, match=match):
            detect_site(*bad)
    with pytest.raises(InputError, match="outside"):
        detect_site(image, 1.0, pit_center_px=(900.0, 10.0))


def _truth_pit(scene) -> np.ndarray:
    pit = np.zeros(scene.frame.shape, np.uint8)
    cv2.fillPoly(pit, [np.rint(scene.pit.outline_px).astype(np.int32).reshape(-1, 1, 2)], 1)
    return pit.astype(bool)


def test_site_from_masks_plans_on_the_truth(site):
    """A perfect detector, without copying stages: the route is clear of every truth hazard."""
    scene, _ = site
    pit = _truth_pit(scene)
    s = site_from_masks(scene.frame, scene.hazard_mask, pit, source="truth")
    assert not s.detected and s.source == "truth" and s.pit.method == "mask"
    plan = plan_on_map(s, _cfg(), seed=0)
    truth_rover = rover_cspace(scene.hazard_mask | pit, 1.0, plan.config.rover.width_m, 0.0)
    r, c = plan.best.path_rc.T
    assert not truth_rover[r, c].any()
    assert plan.best.reachable and plan.to_dict()["hazards"]["detector"] == "mask"
    with pytest.raises(InputError, match="hazard mask"):
        site_from_masks(scene.frame, scene.hazard_mask[:-1], pit, source="truth")
    with pytest.raises(InputError, match="pit mask"):
        site_from_masks(scene.frame, scene.hazard_mask, pit.astype(float), source="truth")
    with pytest.raises(InputError, match="pit mask"):
        site_from_masks(GridFrame((5, 5), 1.0), np.zeros((5, 5), bool), np.zeros((5, 5), bool),
                        source="truth")


def test_planning_space_is_the_papers_space(site):
    _, image = site
    s = detect_site(image, 1.0, SUN)
    ps = planning_space(s, _cfg(), seed=4)
    sp = ps.space
    starts = np.rint(ps.candidates.viable_px[:, ::-1]).astype(np.int64)
    np.testing.assert_array_equal(sp.starts_rc, starts)
    gi, _ = nearest_goals(starts, ps.rim_goals_rc)
    np.testing.assert_array_equal(sp.goals_rc, ps.rim_goals_rc[gi])
    np.testing.assert_array_equal(sp.rim_goals_rc, ps.rim_goals_rc)
    assert sp.size == int(ps.candidates.viable.sum()) and sp.mpp == 1.0
    # the registry's field optimiser is field_optimum on that space
    via_registry = registry.get_optimizer("field")(sp, _cfg(), 0, False)
    direct, _ = field_optimum(ps.costmap, ps.rover_obstacle, 1.0, starts, ps.rim_goals_rc,
                              ps.objective)
    assert via_registry.best.start_rc == direct.best.start_rc
    assert via_registry.best.energy == direct.best.energy


def test_a_new_optimiser_is_one_registry_line(site, monkeypatch):
    def first_start(space, config, seed, progress):
        """Plans the first viable start: a baseline to compare against."""
        ev = space.problem().evaluate(0)
        return OptimizerResult("first", ev if ev.reachable else None, 1)

    monkeypatch.setitem(registry.OPTIMIZERS, "first", first_start)
    cfg = _cfg(optimizer="first")  # the config asks the registry for valid names
    s = detect_site(site[1], 1.0, SUN)
    plan = plan_on_map(s, cfg)
    assert plan.optimizer.name == "first" and plan.optimizer.evaluations == 1
    assert plan.lz_rc == tuple(int(v) for v in plan.space.starts_rc[0])
    monkeypatch.delitem(registry.OPTIMIZERS, "first")
    with pytest.raises(InputError, match="optimizer must be one of field, sa, exhaustive"):
        _cfg(optimizer="first")
    with pytest.raises(InputError, match="optimizer"):
        registry.get_optimizer("first")


def test_config_sections_for_detection_and_illumination(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text("[hazards]\nmin_diameter_m = 3\nstretch_percentiles = [1, 99]\n"
                 "[illumination]\nsun_elevation_deg = 20\nsun_azimuth_deg = 485\n")
    cfg = load_config(p)
    assert cfg.hazards.min_diameter_m == 3.0 and cfg.hazards.stretch_percentiles == (1.0, 99.0)
    assert cfg.illumination == Illumination(20.0, 125.0)
    assert config_from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    bad = [("requirement_m = inf", "requirement_m"), ("[band]\nouter_m = inf", "band.outer_m"),
           ("[sa]\nstep_m = nan", "sa.step_m"), ("length_margin_m = -inf", "length_margin_m"),
           ("[lander]\ndiameter_m = inf", "lander.diameter_m"),
           ("[hazards]\nmax_margin_m = inf", "hazards.max_margin_m"),
           ("[hazards]\nsun_elevation_deg = 30.0", "illumination"),
           ("[hazards]\nmin_diameter_m = 300.0", "min_diameter_m"),
           ("[hazards]\nmser_delta = 2.5", "hazards.mser_delta"),
           ("[hazards]\nnope = 1", "unknown key"),
           ("[illumination]\nsun_elevation_deg = 95.0", "sun_elevation_deg"),
           ("[illumination]\nsun_azimuth_deg = inf", "sun_azimuth_deg"),
           ("[illumination]\nsun_elevation_deg = 'high'", "illumination.sun_elevation_deg"),
           ("illumination = 3", "must be a table")]
    for text, field in bad:
        p.write_text(text)
        with pytest.raises(InputError, match=field) as e:
            load_config(p)
        assert "\n" not in str(e.value) and str(e.value).startswith("mission config:"), text
