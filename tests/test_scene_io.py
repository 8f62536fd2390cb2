"""Scene folder: files a GIS user can open, bit-for-bit round trip, and the ``scene`` command."""

from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import pytest
import tifffile

from planner.core.errors import InputError
from sim.cli import scene as scene_cmd
from sim.scene import SceneParams, generate_scene, load_scene, render_orbital, save_scene


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    s = generate_scene(SceneParams(extent_m=512.0, seed=3))
    img = render_orbital(s, 25.0, 100.0)
    out = tmp_path_factory.mktemp("scene")
    paths = save_scene(s, out, image=img, sun={"elevation_deg": 25.0, "azimuth_deg": 100.0})
    return s, img, out, paths


def test_folder_has_every_file(saved):
    _, _, out, paths = saved
    want = {"image.png", "image.tif", "elevation.tif", "albedo.tif", "hazard_mask.png",
            "truth.json", "rocks.csv", "craters.csv", "params.json", "preview.png", "dtm.tif",
            "dtm.json"}
    assert set(paths) == want
    assert {p.name for p in out.iterdir()} == want  # no temp files left behind
    prev = cv2.imread(str(out / "preview.png"), cv2.IMREAD_UNCHANGED)
    assert prev.ndim == 3 and prev.shape[2] == 3
    # Coloured truth is drawn: some pixels are not grey.
    assert (prev[..., 0] != prev[..., 2]).any()


def test_geotiff_tags(saved):
    _, img, out, _ = saved
    for name, dtype in (("elevation.tif", np.float32), ("image.tif", np.uint8)):
        with tifffile.TiffFile(out / name) as tif:
            page = tif.pages[0]
            assert page.dtype == dtype
            assert page.tags[33550].value == (1.0, 1.0, 0.0)
            assert page.tags[33922].value == (0.0, 0.0, 0.0, -256.0, 256.0, 0.0)
            geo = page.geotiff_tags
            assert int(geo["GTRasterTypeGeoKey"]) == 1
            assert int(geo["ProjLinearUnitsGeoKey"]) == 9001
    assert np.array_equal(tifffile.imread(out / "image.tif"), img)


def test_round_trip_bit_for_bit(saved):
    s, img, out, _ = saved
    t, img2, meta = load_scene(out)
    assert np.array_equal(t.elevation_m, s.elevation_m) and t.elevation_m.dtype == np.float32
    assert np.array_equal(t.albedo, s.albedo)
    assert np.array_equal(t.hazard_mask, s.hazard_mask)
    assert np.array_equal(t.rocks, s.rocks) and t.rocks.size > 1000
    assert np.array_equal(t.craters, s.craters)
    assert np.array_equal(t.mounds, s.mounds)
    assert t.hazards == s.hazards
    assert t.params == s.params
    assert t.frame == s.frame
    assert np.array_equal(t.pit.outline_m, s.pit.outline_m)
    assert t.pit.axes == s.pit.axes
    assert np.array_equal(img2, img)
    assert meta["seed"] == 3 and meta["sun"]["elevation_deg"] == 25.0
    assert meta["frame"]["mpp"] == 1.0
    truth = json.loads((out / "truth.json").read_text())
    assert len(truth["hazards"]) == len(s.hazards)
    assert truth["pit"]["depth_m"] == 50.0
    # The loaded scene renders the same image.
    assert np.array_equal(render_orbital(t, 25.0, 100.0), img)


def test_load_rejects_incomplete_folder(tmp_path):
    with pytest.raises(InputError, match=r"scene folder .* lacks params.json"):
        load_scene(tmp_path)


def _parser():
    p = argparse.ArgumentParser()
    scene_cmd.register(p.add_subparsers(dest="command", required=True))
    return p


def test_scene_command_writes_folder(tmp_path, capsys):
    out = tmp_path / "s"
    args = _parser().parse_args(["scene", "--seed", "2", "--extent", "256", "--mpp", "2",
                                 "--sun-elevation", "20", "--out", str(out)])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert str(out) in text and "craters:" in text
    scene, _, meta = load_scene(out)
    assert scene.frame.shape == (128, 128) and meta["seed"] == 2
    assert meta["sun"] == {"elevation_deg": 20.0, "azimuth_deg": 125.0, "off_nadir_deg": 0.0,
                           "view_azimuth_deg": 0.0}


@pytest.mark.parametrize("argv", [["--mpp", "7"], ["--mpp", "0.2"], ["--sun-elevation", "95"],
                                  ["--off-nadir", "80"], ["--seed", "-1"],
                                  ["--extent", "100"]])
def test_scene_command_bad_values(tmp_path, argv):
    args = _parser().parse_args(["scene", "--out", str(tmp_path / "x"), *argv])
    with pytest.raises(InputError):
        args.func(args)
    assert not (tmp_path / "x").exists()
