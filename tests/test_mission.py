"""The planner end to end on scenes with known truth, and the `plan` command's errors."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from planner.config import BandConfig, MissionConfig
from planner.core.illumination import Illumination
from planner.cspace import clearance_m, rover_cspace
from planner.mission import PLAN_SCHEMA_VERSION, image_terrain, plan_mission, plan_on_map
from planner.site import detect_site
from sim.cli import main as cli
from sim.scene import SceneParams, generate_scene, render_orbital

FIELD_SLACK_CELLS = 2.0  # see test_field_le_exhaustive_le_sa_on_a_scene


@pytest.fixture(scope="module")
def default_site():
    scene = generate_scene(SceneParams(seed=0))
    image = render_orbital(scene, sun_elevation_deg=30.0, sun_azimuth_deg=125.0)
    return scene, image


@pytest.fixture(scope="module")
def default_plan(default_site):
    scene, image = default_site
    # the image's sun elevation is metadata a real orbital image carries
    return plan_mission(image, scene.frame.mpp, MissionConfig(), seed=0, sun_elevation_deg=30.0)


def _dense(polyline_rc: np.ndarray, step: float = 0.1) -> np.ndarray:
    pts = [polyline_rc[:1]]
    for a, b in itertools.pairwise(polyline_rc):
        n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)) + 1)
        pts.append(a + (b - a) * np.linspace(0, 1, n)[:, None])
    return np.rint(np.concatenate(pts)).astype(int)


def test_default_plan_meets_requirement(default_plan):
    p = default_plan
    assert p.length_m >= 550.0
    assert p.best.energy < 20.0  # at-least: a few metres over 555 m, not hundreds
    assert p.best.polyline_length_m <= p.best.grid_length_m + 1e-9
    assert 0.3 < p.candidates.viable_fraction < 0.8


def test_path_avoids_truth_hazards(default_site, default_plan):
    scene, _ = default_site
    p = default_plan
    mpp = scene.frame.mpp
    truth_rover = rover_cspace(scene.hazard_mask, mpp, p.config.rover.width_m, 0.0)
    r, c = p.best.path_rc.T
    assert not truth_rover[r, c].any(), "a grid-path cell lies on a truth hazard"
    d = _dense(p.best.polyline_rc)
    assert not truth_rover[d[:, 0], d[:, 1]].any(), "the waypoint polyline crosses a hazard"
    # the LZ disc (50 m) holds no truth hazard cell
    lr, lc = p.lz_rc
    assert clearance_m(scene.hazard_mask, mpp)[lr, lc] > p.config.lander.diameter_m / 2


def test_default_plan_round_trips(default_site, default_plan, tmp_path):
    """The default scene's plan, saved and read back without re-planning: equal LZ, goal,
    waypoints, rim goals, every raster, candidates, trace and config."""
    from test_plan_io import assert_same_plan

    from planner.plan_io import load_plan, save_plan

    save_plan(default_plan, tmp_path, {"builtin_scene": {"seed": 0}})
    assert_same_plan(load_plan(tmp_path), default_plan)


def test_plan_is_deterministic(default_site, default_plan):
    scene, image = default_site
    again = plan_mission(image, scene.frame.mpp, MissionConfig(), seed=0, sun_elevation_deg=30.0)
    assert again.lz_rc == default_plan.lz_rc and again.goal_rc == default_plan.goal_rc
    np.testing.assert_array_equal(again.best.path_rc, default_plan.best.path_rc)


@pytest.fixture(scope="module")
def small_site():
    scene = generate_scene(SceneParams(seed=3, extent_m=1280.0))
    return scene, render_orbital(scene, sun_elevation_deg=45.0, sun_azimuth_deg=125.0)


@pytest.mark.parametrize("objective", ["deviation", "at-least"])
def test_field_le_exhaustive_le_sa_on_a_scene(small_site, objective):
    scene, image = small_site
    base = MissionConfig(requirement_m=300.0, objective=objective, length_margin_m=0.0,
                         band=BandConfig(inner_m=150.0, outer_m=450.0, candidates=1500))
    # plan_mission is plan_on_map(detect_site(...)) (tests/test_facade.py): the optimisers
    # share one detection and one photoclinometry DTM, as they share the image.
    sun = Illumination(45.0, base.illumination.sun_azimuth_deg)
    site = detect_site(image, scene.frame.mpp, sun, base.hazards, pit=base.pit)
    terrain = image_terrain(image, site, None, base)
    res = {o: plan_on_map(site, base.replace(optimizer=o), seed=1, terrain=terrain)
           for o in ("field", "exhaustive", "sa")}
    e = {o: r.best.energy for o, r in res.items()}
    # exhaustive and SA search the same space (each start with its KNN goal): exact.
    assert e["exhaustive"] <= e["sa"] + 1e-9, e
    # field searches each start with its path-nearest rim goal: a different space, so it can
    # trail by the polyline's discretisation (a cell or two), never by more.
    assert e["field"] <= e["exhaustive"] + FIELD_SLACK_CELLS * scene.frame.mpp, e


def _cli(argv, capsys):
    code = cli(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_plan_command_writes_outputs(small_site, tmp_path, capsys):
    import cv2

    _scene, image = small_site
    img = tmp_path / "site.png"
    cv2.imwrite(str(img), image)
    cfg = tmp_path / "m.toml"
    cfg.write_text("requirement_m = 300.0\n[band]\ninner_m = 150.0\nouter_m = 450.0\n"
                   "candidates = 2000\n")
    out = tmp_path / "out"
    code, stdout, _ = _cli(["plan", str(img), "--mpp", "1.0", "--config", str(cfg),
                            "--sun-elevation", "45", "--overlay", "--out", str(out)], capsys)
    assert code == 0
    doc = json.loads((out / "plan.json").read_text())
    assert doc["schema_version"] == PLAN_SCHEMA_VERSION and doc["lengths_m"]["polyline"] >= 300.0
    assert len(doc["waypoints"]["px"]) == len(doc["waypoints"]["m"]) >= 2
    assert doc["waypoints"]["px"][0] == doc["lz"]["px"]
    assert (out / "plan_overlay.png").stat().st_size > 0 and (out / "rover_map.png").exists()
    assert str(out / "plan.json") in stdout


@pytest.mark.parametrize("case", ["missing", "no_mpp", "pit_outside", "bad_config", "no_viable",
                                  "band_outside", "bad_xy"])
def test_plan_command_bad_input(small_site, tmp_path, capsys, case):
    import cv2

    _scene, image = small_site
    img = tmp_path / "site.png"
    cv2.imwrite(str(img), image)
    cfg = tmp_path / "m.toml"
    argv = ["plan", str(img), "--mpp", "1.0", "--out", str(tmp_path / "o")]
    if case == "missing":
        argv[1] = str(tmp_path / "nope.png")
    elif case == "no_mpp":
        argv = ["plan", str(img)]
    elif case == "pit_outside":
        argv += ["--pit-center", "5000,20"]
    elif case == "bad_config":
        cfg.write_text("optimizer = 'tabu'\n")
        argv += ["--config", str(cfg)]
    elif case == "no_viable":
        cfg.write_text("[lander]\ndiameter_m = 900.0\n[band]\ninner_m = 150.0\nouter_m = 450.0\n")
        argv += ["--config", str(cfg)]
    elif case == "band_outside":
        cfg.write_text("[band]\ninner_m = 5000.0\nouter_m = 6000.0\n")
        argv += ["--config", str(cfg)]
    elif case == "bad_xy":
        argv += ["--pit-center", "12"]
    code, _, err = _cli(argv, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0] and "Traceback" not in err
