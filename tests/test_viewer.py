"""The replay as a reviewer sees it: a small mission recorded, opened in the real rerun viewer
(headless: Xvfb and Mesa's Vulkan driver, ``bench/viewer_screenshot.py``), and the screenshot's
panels checked. The orbit map shows the image's own grey levels (free ground transparent, not
a red blanket) with hazards in colour; the 3-D view shows the terrain and the driven track; the
plots are drawn over the whole drive (the layout opens at its end, not 0.9 s in).

Without Xvfb or a Vulkan driver the test skips locally and fails under CI (``CI`` set): CI
installs them (``.ci/run``)."""

from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from bench.viewer_screenshot import missing_tools, screenshot
from planner.config import BandConfig, LanderConfig, MissionConfig, SAConfig
from planner.mission import plan_mission
from sim.episode import Mission, inputs_from_plan
from sim.replay import record_mission, sim_log_from, view_defaults
from sim.scene import SceneParams, generate_scene, render_orbital

WINDOW_PT = (640, 400)
# Panel interiors as fractions of the screenshot (x0, x1, y0, y1), inside the title bars and
# splitters of the stored layout: map and events left (4:1), 3-D and plots right (1:1).
ORBIT_BOX = (0.02, 0.47, 0.12, 0.72)
DRIVE_3D_BOX = (0.53, 0.97, 0.12, 0.47)
PLOTS_BOX = (0.53, 0.97, 0.58, 0.94)


def _viewer_or_skip() -> None:
    problem = missing_tools()
    if problem:
        if os.environ.get("CI"):
            pytest.fail(problem)
        pytest.skip(problem)


def _box(img: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    h, w = img.shape[:2]
    x0, x1, y0, y1 = box
    return img[int(y0 * h):int(y1 * h), int(x0 * w):int(x1 * w)].astype(np.int32)


def _spread(rgb: np.ndarray) -> np.ndarray:
    """Per pixel max - min channel: 0 for grey, large for a saturated colour."""
    return rgb.max(axis=-1) - rgb.min(axis=-1)


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    """A 512 m site, an SA plan and a real drive (hidden rocks, replans), its replay and the
    viewer's screenshot of it (RGB)."""
    _viewer_or_skip()
    scene = generate_scene(SceneParams(extent_m=512.0, mpp=1.0))
    image = render_orbital(scene)
    cfg = MissionConfig(requirement_m=150.0, optimizer="sa", lander=LanderConfig(10.0),
                        band=BandConfig(60.0, 200.0, 400), sa=SAConfig(iterations=20))
    plan = plan_mission(image, 1.0, cfg, seed=0)
    result = Mission(inputs_from_plan(plan, scene), hidden_rocks=2, seed=0).run()
    d = tmp_path_factory.mktemp("viewer")
    rrd = record_mission(d / "mission.rrd", plan, image, scene, result)
    png = screenshot(rrd, d / "shot.png", WINDOW_PT)
    rgb = cv2.cvtColor(cv2.imread(str(png), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return {"rgb": rgb, "image": image, "views": view_defaults(plan, sim_log_from(result))}


@pytest.mark.slow
def test_orbit_map_shows_the_image_with_hazards(shot):
    orbit = _box(shot["rgb"], ORBIT_BOX)
    lum = orbit.mean(axis=-1)
    assert lum.std() > 8.0 and len(np.unique(orbit.reshape(-1, 3) // 8, axis=0)) > 100
    # Free ground is transparent: most of the panel is grey, at the image's own grey level
    # (a class-0 layer in red tinted every pixel).
    grey = _spread(orbit) < 30
    assert grey.mean() > 0.6
    x0, x1, y0, y1 = (round(v) for v in shot["views"].map_bounds_px)
    img = shot["image"][max(y0, 0):y1, max(x0, 0):x1]
    assert abs(float(np.median(lum[grey])) - float(np.median(img))) < 12.0
    # ... and the hazard layers are drawn, in red.
    red = (orbit[..., 0] - np.maximum(orbit[..., 1], orbit[..., 2])) > 60
    assert red.mean() > 0.005


@pytest.mark.slow
def test_drive_view_and_plots_are_drawn(shot):
    d3 = _box(shot["rgb"], DRIVE_3D_BOX)
    assert (d3.mean(axis=-1) > 60).mean() > 0.2  # the terrain, not the empty dark grid
    r, g, b = d3[..., 0], d3[..., 1], d3[..., 2]
    assert ((r > 200) & (g > 170) & (b < 90)).mean() > 0.002  # the yellow track, driven
    plots = _box(shot["rgb"], PLOTS_BOX)
    assert (_spread(plots) > 80).mean() > 0.01  # coloured series over the whole drive
