"""One run (sim.studies.run_once): the stages it composes give what the stages give by hand,
what was done before an error stays in the result, a result given with its products skips the
stages that made them, and the drive's options reach the simulator. Small built-in scenes
(512 m, 50 m requirement): a run takes a few seconds."""

from __future__ import annotations

import numpy as np
import pytest

from planner.config import config_from_dict
from planner.core.errors import InputError
from sim.studies.run_once import (
    BuiltinScene,
    GivenImage,
    RunResult,
    RunSpec,
    SimOptions,
    drive,
    run_once,
    sim_config,
)

MISSION = {"requirement_m": 50.0, "band": {"inner_m": 60.0, "outer_m": 110.0,
                                           "candidates": 2000}}
WALL = ("wall", "real_time_factor")


def small_source(seed: int = 3) -> BuiltinScene:
    from sim.scene import SceneParams

    return BuiltinScene(SceneParams(seed=seed, extent_m=512.0), sun_elevation_deg=30.0,
                        sun_azimuth_deg=125.0)


def spec(**kw) -> RunSpec:
    base = {"source": small_source(), "mission": config_from_dict(MISSION), "seed": 0,
            "sim": SimOptions(hidden_rocks=1, seed=0)}
    base.update(kw)
    return RunSpec(**base)


def no_wall(d: dict) -> dict:
    """A report dict without the wall-clock figures (they vary run to run)."""
    out = {}
    for k, v in d.items():
        if any(w in k for w in WALL):
            continue
        out[k] = no_wall(v) if isinstance(v, dict) else v
    return out


@pytest.fixture(scope="module")
def base():
    seen: list[str] = []
    run = run_once(spec(), on_stage=lambda name, r: seen.append(name))
    return run, seen


def test_run_once_is_the_stages_by_hand(base):
    from planner.mission import plan_mission
    from sim.episode import Mission, inputs_from_plan
    from sim.scene import generate_scene, render_orbital

    run, seen = base
    assert seen == ["scene", "plan", "setup", "sim"] and run.stage == "done"
    assert set(run.timings_s) == {"scene_s", "render_s", "plan_s", "setup_s", "sim_s"}
    scene = generate_scene(small_source().params)
    image = render_orbital(scene, 30.0, 125.0)
    np.testing.assert_array_equal(run.image, image)
    # The planner gets the image's sun (both angles, its metadata) and the scene's orbital DTM
    # product, never the truth elevation.
    from planner.core.illumination import Illumination
    from planner.terrain import terrain_from_dem
    from sim.scene.dtm import orbital_dtm

    dtm = orbital_dtm(scene)
    terrain = terrain_from_dem(dtm.elevation_m, dtm.frame.mpp, scene.frame, dtm.description)
    cfg = config_from_dict(MISSION).replace(illumination=Illumination(30.0, 125.0))
    plan = plan_mission(image, 1.0, cfg, seed=0, terrain=terrain)
    np.testing.assert_array_equal(run.plan.waypoints_m, plan.waypoints_m)
    assert run.plan.lz_rc == plan.lz_rc and run.plan.goal_rc == plan.goal_rc
    report = Mission(inputs_from_plan(plan, scene), hidden_rocks=1, seed=0).run().report
    assert run.report is not None
    assert no_wall(run.report.to_dict()) == no_wall(report.to_dict())


def test_drive_options_reach_the_simulator(base):
    run, _ = base
    other = drive(run.inputs, SimOptions(hidden_rocks=2, seed=5, overrides={"time_factor": 2.5}))
    rep = other.report.to_dict()
    assert rep["seed"] == 5 and rep["hidden"]["placed"] == 2
    assert set(other.timings_s) == {"setup_s", "sim_s"} and other.stage == "sim"
    assert run.report.to_dict()["hidden"]["placed"] == 1


def test_what_was_done_before_an_error_stays(tmp_path):
    far = config_from_dict({**MISSION, "band": {"inner_m": 400.0, "outer_m": 500.0,
                                                "candidates": 500}})
    r = RunResult()
    with pytest.raises(InputError, match="outside the image"):
        run_once(spec(mission=far), r, replay_to=tmp_path / "x.rrd")
    assert r.stage == "plan" and r.plan is None and r.report is None
    assert r.scene is not None and r.image is not None and r.image.shape == (512, 512)
    assert "render_s" in r.timings_s and "plan_s" not in r.timings_s
    assert not (tmp_path / "x.rrd").exists()


def test_a_given_result_skips_the_stages_that_made_it(base, tmp_path):
    run, _ = base
    given = RunResult(scene=run.scene, image=run.image, plan=run.plan)
    out = run_once(spec(sim=None), given, replay_to=tmp_path / "plan.rrd")
    assert out is given and out.plan is run.plan and out.mission is None
    assert set(out.timings_s) == {"replay_s"} and out.stage == "done"
    assert out.replay == tmp_path / "plan.rrd" and out.replay.stat().st_size > 10_000


def test_a_given_image(base, tmp_path):
    run, _ = base
    # With its truth scene and the scene's orbital DTM as its --dem: the same plan as the
    # built-in source (which plans on that DTM product), and a drive on the scene.
    from sim.scene.dtm import orbital_dtm
    from sim.scene.io import _write_tif

    dem = _write_tif(tmp_path / "dtm.tif", orbital_dtm(run.scene).on_grid(run.scene.frame),
                     run.scene.frame)
    src = GivenImage(run.image, 1.0, sun_elevation_deg=30.0, sun_azimuth_deg=125.0,
                     scene=run.scene, dem_path=str(dem))
    out = run_once(spec(source=src, sim=None))
    np.testing.assert_array_equal(out.plan.waypoints_m, run.plan.waypoints_m)
    assert out.plan.source == "array" and run.plan.source == "builtin"
    # Without a DTM it is planned on photoclinometry, and says so.
    pc = run_once(spec(source=GivenImage(run.image, 1.0, sun_elevation_deg=30.0,
                                         sun_azimuth_deg=125.0, scene=run.scene), sim=None))
    assert any("photoclinometry" in n for n in pc.plan.notes)
    # Without one, and with no DEM nor sun azimuth for photoclinometry: no terrain to drive.
    bare = GivenImage(run.image, 1.0, sun_elevation_deg=30.0)
    r = RunResult()
    with pytest.raises(InputError, match="terrain"):
        run_once(spec(source=bare), r)
    assert r.stage == "setup" and r.plan is not None and r.mission is None


def test_sim_config_overrides():
    cfg = sim_config({"time_factor": 2.5, "hidden_d_m": [0.5, 0.9]})
    assert cfg.time_factor == 2.5 and cfg.hidden_d_m == (0.5, 0.9)
    with pytest.raises(InputError, match="no_such"):
        sim_config({"no_such": 1})
    with pytest.raises(InputError, match=r"campaign \[sim\].*sensor"):
        sim_config({"sensor": {}}, "campaign [sim]")
    with pytest.raises(InputError, match="out of range"):
        sim_config({"time_factor": -1.0})
