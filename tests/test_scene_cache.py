"""The scene cache (sim.scene.cache): a scene and its image read back are the ones the
generator and renderer make, bit for bit; any parameter or code change is a new key; damaged or
concurrently written entries never give a wrong scene; a run planned from the cache is the run
planned without it. Small scenes (512 m) so a build takes a second or two."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

import sim.scene.cache as cache_mod
from planner.config import config_from_dict
from planner.plan_io import plan_document
from sim.scene import SceneParams, generate_scene, render_orbital
from sim.scene.cache import SceneCache, render_key, scene_key
from sim.scene.rocks import RockParams
from sim.studies.run_once import BuiltinScene, RunSpec, run_once

SMALL = SceneParams(seed=3, extent_m=512.0)
SUN = (30.0, 125.0)
ARRAYS = ("elevation_m", "albedo", "hazard_mask", "rocks", "craters", "mounds")


def _same_scene(a, b) -> None:
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y), name
    assert [h.to_dict() for h in a.hazards] == [h.to_dict() for h in b.hazards]
    assert a.pit.to_dict() == b.pit.to_dict()
    assert a.params == b.params and a.frame == b.frame


@pytest.fixture(scope="module")
def reference():
    scene = generate_scene(SMALL)
    return scene, render_orbital(scene, *SUN)


def test_read_back_is_what_the_generator_and_renderer_make(tmp_path, reference):
    ref, ref_img = reference
    first = SceneCache(tmp_path)
    built = first.scene(SMALL)
    img = first.image(built, *SUN)
    assert (first.stats.scene_builds, first.stats.image_builds) == (1, 1)
    again = SceneCache(tmp_path)  # a new process would see only the folder
    scene = again.scene(SMALL)
    image = again.image(scene, *SUN)
    assert (again.stats.scene_hits, again.stats.image_hits) == (1, 1)
    assert again.stats.scene_builds == again.stats.image_builds == 0
    _same_scene(ref, scene)
    assert np.array_equal(image, ref_img) and np.array_equal(img, ref_img)
    # The rocks stamped at render time come from the cached tables: same image again.
    assert np.array_equal(render_orbital(scene, *SUN), ref_img)
    # Cached arrays are shared read-only: a caller cannot corrupt the entry in place.
    with pytest.raises(ValueError):
        scene.elevation_m[0, 0] = 1.0
    with pytest.raises(ValueError):
        image[0, 0] = 0


def test_a_scene_from_elsewhere_is_rendered_not_looked_up(tmp_path, reference):
    _, ref_img = reference
    c = SceneCache(tmp_path)
    c.image(c.scene(SMALL), *SUN)  # the entry and its image exist
    edited = generate_scene(SMALL)
    edited.rocks = edited.rocks[:0]  # same params, other content
    img = c.image(edited, *SUN)
    assert c.stats.image_builds == 2 and not np.array_equal(img, ref_img)
    assert np.array_equal(img, render_orbital(edited, *SUN))


def test_every_parameter_and_the_code_are_in_the_key(tmp_path, monkeypatch):
    keys = {scene_key(SMALL), scene_key(SceneParams(seed=4, extent_m=512.0)),
            scene_key(SceneParams(seed=3, extent_m=640.0)),
            scene_key(SceneParams(seed=3, extent_m=512.0, rocks=RockParams(k=0.05)))}
    assert len(keys) == 4
    assert scene_key(SceneParams(seed=3, extent_m=512.0)) == scene_key(SMALL)  # stable
    assert len({render_key(*SUN), render_key(31.0, 125.0), render_key(30.0, 126.0),
                render_key(*SUN, off_nadir_deg=5.0)}) == 4
    old = scene_key(SMALL)
    monkeypatch.setattr(cache_mod, "_code_version", "another version of the code")
    assert scene_key(SMALL) != old
    # A real edit changes the version: it hashes the source files themselves.
    monkeypatch.setattr(cache_mod, "_code_version", None)
    v1 = cache_mod.code_version()
    monkeypatch.setattr(cache_mod, "_SOURCE_DIRS", ("sim/scene",))
    monkeypatch.setattr(cache_mod, "_code_version", None)
    assert cache_mod.code_version() != v1


def test_a_damaged_entry_is_rebuilt(tmp_path, reference):
    ref, _ = reference
    SceneCache(tmp_path).scene(SMALL)
    entry = tmp_path / "scenes" / scene_key(SMALL)
    (entry / "elevation_m.npy").write_bytes(b"not an array")
    c = SceneCache(tmp_path)
    _same_scene(ref, c.scene(SMALL))
    assert c.stats.scene_builds == 1 and c.stats.scene_hits == 0
    # ... and stored again whole.
    c2 = SceneCache(tmp_path)
    _same_scene(ref, c2.scene(SMALL))
    assert c2.stats.scene_hits == 1
    # An entry whose parameters are not the key's (a collision, a hand edit) is not used.
    meta = json.loads((entry / "meta.json").read_text())
    meta["params"]["seed"] = 99
    (entry / "meta.json").write_text(json.dumps(meta))
    c3 = SceneCache(tmp_path)
    c3.scene(SMALL)
    assert c3.stats.scene_builds == 1


def test_concurrent_builders_leave_one_whole_entry(tmp_path, reference):
    ref, _ = reference
    out: list = []
    threads = [threading.Thread(target=lambda: out.append(SceneCache(tmp_path).scene(SMALL)))
               for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(out) == 2
    for s in out:
        _same_scene(ref, s)
    entries = sorted(p.name for p in (tmp_path / "scenes").iterdir())
    assert entries == [scene_key(SMALL)]  # no temporary folder left behind
    _same_scene(ref, SceneCache(tmp_path).scene(SMALL))


def test_off_and_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv(cache_mod.ENV_VAR, "off")
    assert not SceneCache.from_option(None).enabled
    monkeypatch.setenv(cache_mod.ENV_VAR, str(tmp_path / "c"))
    assert SceneCache.from_option(None).root == tmp_path / "c"
    assert SceneCache.from_option(str(tmp_path / "d")).root == tmp_path / "d"
    assert not SceneCache.from_option("off").enabled
    monkeypatch.delenv(cache_mod.ENV_VAR)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert SceneCache.from_option(None).root == tmp_path / "xdg" / "rover-mission"
    off = SceneCache(None)
    off.scene(SceneParams(seed=5, extent_m=256.0, pit=None))
    assert off.stats.scene_builds == 1 and not (tmp_path / "xdg").exists()


def test_a_plan_from_the_cache_is_the_plan_without_it(tmp_path):
    mission = config_from_dict({"requirement_m": 100.0, "band": {
        "inner_m": 70.0, "outer_m": 180.0, "candidates": 2000}})
    spec = RunSpec(BuiltinScene(SMALL, *SUN), mission, seed=0, sim=None)
    docs = []
    for cache in ("off", str(tmp_path), str(tmp_path)):  # none, cold, warm
        r = run_once(RunSpec(spec.source, spec.mission, spec.seed, sim=None, scene_cache=cache))
        d = plan_document(r.plan)
        d.pop("timings_s")
        docs.append(json.dumps(d, sort_keys=True))
    assert docs[0] == docs[1] == docs[2]
    assert (tmp_path / "scenes" / scene_key(SMALL)).is_dir()
    assert len(list((tmp_path / "terrain").glob("refined-*.npz"))) == 1  # the warm run read it


def test_the_dtm_product_read_back_is_the_one_made(tmp_path, reference):
    from sim.scene.dtm import DTMParams, orbital_dtm

    ref, _ = reference
    want = orbital_dtm(ref)
    c = SceneCache(tmp_path)
    made = c.dtm(c.scene(SMALL))
    again = SceneCache(tmp_path)
    got = again.dtm(again.scene(SMALL))
    assert again.stats.image_hits == 1 and again.stats.image_builds == 0
    for d in (made, got):
        assert np.array_equal(d.elevation_m, want.elevation_m) and d.frame == want.frame
        assert d.seed == want.seed and d.params == want.params
    other = again.dtm(again.scene(SMALL), DTMParams(vertical_sigma_m=0.5))  # its own entry
    assert again.stats.image_builds == 1
    assert np.array_equal(other.elevation_m,
                          orbital_dtm(ref, DTMParams(vertical_sigma_m=0.5)).elevation_m)


def test_the_refined_dtm_memo_is_refine_with_shading(tmp_path, reference):
    from planner.core.illumination import Illumination
    from planner.terrain import refine_with_shading, terrain_from_dem
    from sim.scene.dtm import orbital_dtm

    ref, img = reference
    d = orbital_dtm(ref)
    dem = terrain_from_dem(d.elevation_m, d.frame.mpp, ref.frame, d.description)
    sun, window = Illumination(*SUN), (100, 400, 120, 380)
    want = refine_with_shading(dem, img, sun, 4.0, window)
    made = SceneCache(tmp_path).refined_terrain(dem, img, sun, 4.0, window)
    again = SceneCache(tmp_path)  # a new process: read back
    got = again.refined_terrain(dem, img, sun, 4.0, window)
    assert again.stats.image_hits == 1 and again.stats.image_builds == 0
    for t in (made, got):
        assert np.array_equal(t.elevation_m, want.elevation_m) and t.frame == want.frame
        assert (t.kind, t.source, t.trust) == (want.kind, want.source, want.trust)
    # Any input is in the key: another image, window or split is made, not read back.
    other = img.copy()
    other[200, 200] ^= 1
    for args in ((other, sun, 4.0, window), (img, sun, 4.0, (100, 400, 120, 381)),
                 (img, sun, 5.0, window), (img, Illumination(31.0, 125.0), 4.0, window)):
        t = again.refined_terrain(dem, *args)
        assert np.array_equal(t.elevation_m, refine_with_shading(dem, *args).elevation_m)
    assert again.stats.image_builds == 4 and len(list((tmp_path / "terrain").iterdir())) == 5
    assert np.array_equal(SceneCache(None).refined_terrain(dem, img, sun, 4.0, window)
                          .elevation_m, want.elevation_m)
