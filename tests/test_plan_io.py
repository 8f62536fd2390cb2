"""The plan product: save_plan then load_plan gives back the same plan (every field a reader
uses) without re-planning, and every kind of defect in the files is a one-line InputError
naming plan.json and the field."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from planner.config import BandConfig, LanderConfig, MissionConfig, SAConfig
from planner.core.errors import InputError
from planner.mission import plan_mission
from planner.overlay import draw_plan
from planner.plan_io import ARRAYS_FILE, PLAN_FILE, RASTERS, load_plan, save_plan
from sim.scene import SceneParams, generate_scene, render_orbital


@pytest.fixture(scope="module")
def site():
    scene = generate_scene(SceneParams(extent_m=512.0, mpp=1.0))
    return scene, render_orbital(scene)


def _cfg(optimizer: str) -> MissionConfig:
    return MissionConfig(requirement_m=150.0, optimizer=optimizer, lander=LanderConfig(10.0),
                         band=BandConfig(60.0, 200.0, 400), sa=SAConfig(iterations=20))


@pytest.fixture(scope="module")
def sa_plan(site):
    _, image = site
    return plan_mission(image, 1.0, _cfg("sa"), seed=3, sun_elevation_deg=30.0)


@pytest.fixture(scope="module")
def saved(sa_plan, site, tmp_path_factory):
    out = tmp_path_factory.mktemp("plan")
    paths = save_plan(sa_plan, out, {"builtin_scene": {"seed": 0}}, overlay=True,
                      image=site[1])
    return out, paths


def assert_same_plan(a, b) -> None:
    """Every field that the replay, the overlay, the episode and the CLI read from a Plan."""
    assert a.frame == b.frame and a.config == b.config and a.seed == b.seed
    assert a.objective == b.objective and a.source == b.source
    assert a.sun_elevation_deg == b.sun_elevation_deg
    assert a.lz_rc == b.lz_rc and a.goal_rc == b.goal_rc
    for key in ("start_index", "grid_length_m", "polyline_length_m", "energy", "expanded"):
        assert getattr(a.best, key) == getattr(b.best, key), key
    assert a.best.cost_m == pytest.approx(b.best.cost_m, rel=1e-12)
    np.testing.assert_array_equal(a.best.path_rc, b.best.path_rc)
    np.testing.assert_array_equal(a.best.polyline_rc, b.best.polyline_rc)
    np.testing.assert_array_equal(a.waypoints_m, b.waypoints_m)
    np.testing.assert_array_equal(a.rim_goals_rc, b.rim_goals_rc)
    for key in ("lander_obstacle", "rover_obstacle", "costmap"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    np.testing.assert_array_equal(a.hazards.occupancy, b.hazards.occupancy)
    np.testing.assert_array_equal(a.hazards.labels, b.hazards.labels)
    assert a.hazards.params == b.hazards.params and a.hazards.counts == b.hazards.counts
    assert a.hazards.sun_azimuth_deg == b.hazards.sun_azimuth_deg
    assert [(r.center_px, r.equivalent_diameter_m, r.kind, r.polarity, r.has_dark,
             r.has_bright) for r in a.hazards.regions] == \
        [(r.center_px, r.equivalent_diameter_m, r.kind, r.polarity, r.has_dark, r.has_bright)
         for r in b.hazards.regions]
    for ra, rb in zip(a.hazards.regions[:50], b.hazards.regions[:50], strict=False):
        np.testing.assert_array_equal(ra.pixels, rb.pixels)
        np.testing.assert_array_equal(ra.outline_px(), rb.outline_px())
    np.testing.assert_array_equal(a.pit.mask, b.pit.mask)
    np.testing.assert_array_equal(a.pit.outline_px, b.pit.outline_px)
    np.testing.assert_array_equal(a.pit.rim_px, b.pit.rim_px)
    assert a.pit.center_px == b.pit.center_px and a.pit.method == b.pit.method
    for key in ("px", "viable", "inside"):
        np.testing.assert_array_equal(getattr(a.candidates, key), getattr(b.candidates, key))
    assert a.optimizer.name == b.optimizer.name
    assert a.optimizer.evaluations == b.optimizer.evaluations
    assert a.optimizer.trace == b.optimizer.trace
    assert len(a.optimizer.trace_paths) == len(b.optimizer.trace_paths)
    for pa, pb in zip(a.optimizer.trace_paths, b.optimizer.trace_paths, strict=True):
        assert (pa is None) == (pb is None)
        if pa is not None:
            np.testing.assert_array_equal(pa, pb)
    assert a.timings_s == pytest.approx(b.timings_s, abs=1e-4)
    np.testing.assert_array_equal(a.space.starts_rc, b.space.starts_rc)
    np.testing.assert_array_equal(a.space.goals_rc, b.space.goals_rc)
    assert (a.terrain is None) == (b.terrain is None)
    if a.terrain is not None:
        assert (a.terrain.terrain.kind, a.terrain.terrain.source, a.terrain.terrain.trust) == \
            (b.terrain.terrain.kind, b.terrain.terrain.source, b.terrain.terrain.trust)
        for key in ("rover_slope_deg", "step_m", "lander_slope_deg", "wall"):
            np.testing.assert_array_equal(getattr(a.terrain, key), getattr(b.terrain, key),
                                          err_msg=key)
        np.testing.assert_array_equal(a.route_terrain.slope_deg, b.route_terrain.slope_deg)
    assert a.goals.mode == b.goals.mode and a.notes == b.notes
    np.testing.assert_array_equal(a.goals.edge, b.goals.edge)
    assert (a.goals.vantages is None) == (b.goals.vantages is None)
    if a.goals.vantages is not None:
        for key in ("cells_rc", "view", "edge_m", "targets_rc", "weights"):
            np.testing.assert_array_equal(getattr(a.goals.vantages, key),
                                          getattr(b.goals.vantages, key), err_msg=key)
        assert a.goal_view == b.goal_view
    assert a.summary() == b.summary()


def test_round_trip_small_plan(sa_plan, saved, site):
    out, paths = saved
    # Planned on photoclinometry (sun elevation given, azimuth estimated): the elevation it was
    # planned on is part of the product.
    assert sa_plan.terrain is not None and sa_plan.terrain.terrain.kind == "photoclinometry"
    assert set(paths) == {*RASTERS, "arrays", "overlay", "plan", "terrain"}
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary left
    back = load_plan(out)
    assert_same_plan(back, sa_plan)
    assert len(sa_plan.optimizer.trace) == 20 and sa_plan.optimizer.trace_paths
    # The plan.json path works as well as its folder; the rebuilt plan serves the overlay.
    again = load_plan(out / PLAN_FILE)
    np.testing.assert_array_equal(draw_plan(site[1], again), draw_plan(site[1], sa_plan))
    doc = json.loads((out / PLAN_FILE).read_text())
    assert doc["provenance"] == {"builtin_scene": {"seed": 0}}
    assert doc["config"]["illumination"]["sun_elevation_deg"] == 30.0
    assert doc["rover_map"]["file"] == "rover_map.png"
    assert doc["schema_version"] == 3 and doc["costmap"]["layers"] == ["obstacles", "slope",
                                                                      "step"]
    route = doc["terrain"]["route"]
    assert route["worst_slope_deg"] == pytest.approx(max(route["profile"]["slope_deg"]),
                                                     abs=0.01)
    assert route["worst_slope_deg"] <= doc["terrain"]["slope_limit_deg"]
    assert doc["goal"]["view"] >= doc["vantages"]["min_view"]
    assert any(n.startswith("terrain: photoclinometry") for n in doc["notes"])
    # The rover map PNG is the rover C-space, lossless.
    png = cv2.imread(str(out / "rover_map.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(png == 255, sa_plan.rover_obstacle)


def test_round_trip_mask_site_and_unreachable_trace(site, tmp_path):
    """A plan on a caller's masks (no detection settings) and an SA trace holding an
    unreachable candidate (infinite energy: null in JSON) come back as they were."""
    from planner.mission import plan_on_map, site_from_masks

    scene, _ = site
    pit = np.zeros(scene.frame.shape, bool)
    cv2.fillPoly(pit.view(np.uint8), [np.rint(scene.pit.outline_px).astype(np.int32)], 1)
    s = site_from_masks(scene.frame, scene.hazard_mask & ~pit, pit, source="truth")
    plan = plan_on_map(s, _cfg("sa"), seed=1)
    plan.optimizer.trace[0]["candidate_energy"] = math.inf  # as for an unreachable candidate
    save_plan(plan, tmp_path)
    back = load_plan(tmp_path)
    assert back.hazards.params is None and math.isnan(back.hazards.noise_sigma)
    assert back.optimizer.trace[0]["candidate_energy"] == math.inf
    assert_same_plan(back, plan)


def _copy(saved, tmp_path) -> tuple[Path, dict]:
    out = tmp_path / "p"
    shutil.copytree(saved[0], out)
    return out, json.loads((out / PLAN_FILE).read_text())


def _set(doc: dict, dotted: str, value) -> None:
    node = doc
    *head, last = dotted.split(".")
    for k in head:
        node = node[k]
    if value is _DELETE:
        del node[last]
    else:
        node[last] = value


_DELETE = object()


def _png(path: Path, array: np.ndarray) -> None:
    assert cv2.imwrite(str(path), array)


def _npz_without(out: Path, key: str, replace: np.ndarray | None = None) -> None:
    with np.load(out / ARRAYS_FILE) as z:
        arrays = {k: z[k] for k in z.files if k != key}
    if replace is not None:
        arrays[key] = replace
    np.savez(out / ARRAYS_FILE, **arrays)


CORRUPTIONS = {
    # field class: schema
    "schema name": (lambda o, d: _set(d, "schema", "other/plan"), "schema"),
    "schema v1": (lambda o, d: _set(d, "schema_version", 1), "schema_version"),
    "schema v99": (lambda o, d: _set(d, "schema_version", 99), "schema_version"),
    # numbers finite and in range
    "mpp text": (lambda o, d: _set(d, "frame.mpp", "1"), "frame.mpp"),
    "mpp negative": (lambda o, d: _set(d, "frame.mpp", -1.0), "frame.mpp"),
    "seed float": (lambda o, d: _set(d, "seed", 1.5), "seed"),
    "config inf": (lambda o, d: _set(d, "config.band.outer_m", math.inf), "config"),
    "objective": (lambda o, d: _set(d, "objective.name", "deviation"), "objective.name"),
    "timing nan": (lambda o, d: _set(d, "timings_s.pit", math.nan), "timings_s.pit"),
    "trace entry": (lambda o, d: _set(d, "optimizer.trace", [3]), "optimizer.trace[0]"),
    "trace inf": (lambda o, d: d["optimizer"]["trace"][0].update(temperature_m=math.inf),
                  "optimizer.trace[0].temperature_m"),
    "missing goal": (lambda o, d: _set(d, "goal", _DELETE), "goal.px"),
    # shapes consistent with the frame
    "frame shape": (lambda o, d: _set(d, "frame.shape_rows_cols", [500, 512]),
                    "rasters.rover_map.file"),
    "regions": (lambda o, d: _set(d, "hazards.regions", 3), "hazards.regions"),
    "candidates": (lambda o, d: _set(d, "candidates.total", 401), "candidates_px"),
    # waypoints (K >= 2, 2) finite, on the grid, LZ to goal; the grid path 8-connected
    "waypoint nan": (lambda o, d: d["waypoints"]["px"][1].__setitem__(0, math.nan),
                     "waypoints.px"),
    "one waypoint": (lambda o, d: _set(d, "waypoints.px", d["waypoints"]["px"][:1]),
                     "waypoints.px"),
    "waypoint off": (lambda o, d: d["waypoints"]["px"][1].__setitem__(0, 9999.0),
                     "waypoints.px"),
    "waypoint shape": (lambda o, d: _set(d, "waypoints.px", [[1, 2, 3], [4, 5, 6]]),
                       "waypoints.px"),
    "path gap": (lambda o, d: _set(d, "grid_path.px", d["grid_path"]["px"][::2]
                                   + d["grid_path"]["px"][-1:]), "grid_path.px"),
    # lengths recomputed, not trusted
    "length": (lambda o, d: _set(d, "lengths_m.polyline", 600.0), "lengths_m.polyline"),
    # raster files: plain names inside the folder, PNGs of the frame's shape, 0/255
    "raster up": (lambda o, d: _set(d, "rasters.rover_map.file", "../rover_map.png"),
                  "rasters.rover_map.file"),
    "raster absolute": (lambda o, d: _set(d, "rasters.pit_mask.file", "/etc/hostname"),
                        "rasters.pit_mask.file"),
    "raster missing": (lambda o, d: (o / "hazard_mask.png").unlink(),
                       "rasters.hazard_mask.file"),
    "raster shape": (lambda o, d: _png(o / "lander_map.png", np.zeros((10, 10), np.uint8)),
                     "rasters.lander_map.file"),
    "raster values": (lambda o, d: _png(o / "pit_mask.png", np.full((512, 512), 7, np.uint8)),
                      "rasters.pit_mask.file"),
    "raster colour": (lambda o, d: _png(o / "rover_map.png", np.zeros((512, 512, 3), np.uint8)),
                      "rasters.rover_map.file"),
    "raster swapped": (lambda o, d: _png(o / "rover_map.png", np.zeros((512, 512), np.uint8)),
                       "rasters.rover_map.file"),
    "not a png": (lambda o, d: (o / "hazard_mask.png").write_bytes(b"nope"),
                  "rasters.hazard_mask.file"),
    # the arrays beside it
    "arrays missing": (lambda o, d: (o / ARRAYS_FILE).unlink(), "arrays.file"),
    "arrays key": (lambda o, d: _npz_without(o, "candidates_viable"), "candidates_viable"),
    "arrays nan": (lambda o, d: _npz_without(o, "candidates_px", np.full((400, 2), np.nan)),
                   "candidates_px"),
    "arrays garbage": (lambda o, d: (o / ARRAYS_FILE).write_bytes(b"PK\x03\x04junk"),
                       "arrays.file"),
    # the terrain it was planned on
    "terrain kind": (lambda o, d: _set(d, "terrain.kind", "lidar"), "terrain.kind"),
    "terrain missing": (lambda o, d: (o / "terrain_m.tif").unlink(), "terrain.file"),
    "terrain garbage": (lambda o, d: (o / "terrain_m.tif").write_bytes(b"II*\x00junk"),
                        "terrain.file"),
    "terrain limit": (lambda o, d: _set(d, "terrain.slope_limit_deg", 30.0),
                      "terrain.slope_limit_deg"),
    "vantages": (lambda o, d: _npz_without(o, "vantage_view", np.zeros(3)), "vantage_"),
}


@pytest.mark.parametrize("case", sorted(CORRUPTIONS))
def test_corrupted_plan_gives_one_line_error(saved, tmp_path, case):
    out, doc = _copy(saved, tmp_path)
    corrupt, field = CORRUPTIONS[case]
    corrupt(out, doc)
    (out / PLAN_FILE).write_text(json.dumps(doc, allow_nan=True))
    with pytest.raises(InputError) as e:
        load_plan(out)
    msg = str(e.value)
    assert "\n" not in msg and PLAN_FILE in msg and field in msg, msg


def test_version_2_plan_reads_back(site, tmp_path):
    """A plan.json of version 2 (before terrain and vantages) still loads: the paper's
    planner, a costmap of obstacles only."""
    from planner.config import GoalConfig, TerrainConfig

    _, image = site
    cfg = _cfg("field").replace(terrain=TerrainConfig(source="none"),
                                goal=GoalConfig(mode="nearest-rim"))
    plan = plan_mission(image, 1.0, cfg, seed=2, sun_elevation_deg=30.0)
    save_plan(plan, tmp_path)
    doc = json.loads((tmp_path / PLAN_FILE).read_text())
    for key in ("vantages", "terrain", "notes"):
        del doc[key]
    for key in ("terrain", "goal"):
        del doc["config"][key]
    for key in ("max_slope_deg", "max_step_m"):
        del doc["config"]["rover"][key]
    for key in ("max_slope_deg", "footprint_m"):
        del doc["config"]["lander"][key]
    doc["goal"] = {k: doc["goal"][k] for k in ("px", "m")}
    doc["schema_version"] = 2
    (tmp_path / PLAN_FILE).write_text(json.dumps(doc))
    back = load_plan(tmp_path)
    assert back.terrain is None and back.goals.mode == "nearest-rim"
    assert back.config == plan.config  # the config as made (with the image's sun)
    assert back.lz_rc == plan.lz_rc and back.goal_rc == plan.goal_rc
    np.testing.assert_array_equal(back.costmap, plan.costmap)


def test_unreadable_plan_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_plan(tmp_path)
    (tmp_path / PLAN_FILE).write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_plan(tmp_path)
    (tmp_path / PLAN_FILE).write_text("[1, 2]")
    with pytest.raises(InputError, match="expected a JSON object"):
        load_plan(tmp_path / PLAN_FILE)


def test_overlay_needs_the_image(sa_plan, tmp_path):
    with pytest.raises(InputError, match="overlay"):
        save_plan(sa_plan, tmp_path, overlay=True)
