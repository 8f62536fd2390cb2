"""Readers on GDAL: a JPEG2000 header checked before decoding, the pixel limit from memory,
a PDS3 label's scale, CRS and sun, DEMs put on the image grid by their georeference (a 2 m DTM
under a 0.5 m image), refused when they do not overlap or are in another CRS, and physically
impossible heights treated as no-data."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from gis_helpers import MOON_EQC, ORIGIN_XY_M, write_raster
from rasterio.transform import from_origin

from planner.core import raster
from planner.core.errors import InputError
from planner.core.raster import load_image
from planner.orbital.dem import MAX_ABS_HEIGHT_M, load_dem, read_dem

ROOT = Path(__file__).resolve().parents[1]


def _huge_jp2(path: Path, side: int = 15000) -> Path:
    """A valid small JPEG2000 whose header (ihdr box and SIZ marker) declares side x side."""
    import imagecodecs

    b = bytearray(imagecodecs.jpeg2k_encode(np.zeros((64, 64), np.uint8), level=0))
    i = b.find(b"ihdr")
    b[i + 4:i + 12] = struct.pack(">II", side, side)
    j = b.find(b"\xff\x51")  # SIZ: Lsiz, Rsiz, Xsiz, Ysiz, XOsiz, YOsiz, XTsiz, YTsiz
    b[j + 6:j + 14] = struct.pack(">II", side, side)
    b[j + 22:j + 30] = struct.pack(">II", side, side)
    path.write_bytes(bytes(b))
    return path


def test_jp2_header_refused_before_decoding(tmp_path):
    p = _huge_jp2(tmp_path / "bomb.jp2")
    assert p.stat().st_size < 1000
    code = (
        "import json, resource, sys, time\n"
        "from planner.core.raster import load_image\n"
        "from planner.core.errors import InputError\n"
        "t0 = time.perf_counter()\n"
        "try:\n"
        f"    load_image({str(p)!r}, mpp=1.0); msg = None\n"
        "except InputError as e:\n"
        "    msg = str(e)\n"
        "s = time.perf_counter() - t0\n"
        "try:  # this program's own peak (getrusage would count the parent's before exec)\n"
        "    hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')]\n"
        "    rss = int(hwm[0].split()[1]) / 1024\n"
        "except OSError:\n"
        "    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024\n"
        "print(json.dumps({'msg': msg, 's': s, 'rss_mb': rss}))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=120, check=True)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["msg"] is not None and "15000 x 15000" in r["msg"] and str(p) in r["msg"]
    assert "\n" not in r["msg"]
    assert r["rss_mb"] < 400, r  # 15000^2 decoded would be 225 MB at least, 1.3 GB in OpenJPEG
    assert r["s"] < 10.0, r


def test_jp2_header_refused_on_any_machine(tmp_path, monkeypatch):
    """Even where memory would allow 15000^2, 225 bytes cannot hold them: refused unread."""
    monkeypatch.setattr(raster, "MAX_PIXELS", 10**12)
    p = _huge_jp2(tmp_path / "bomb.jp2")
    with pytest.raises(InputError, match=r"declares 15000 x 15000 pixels in \d+ bytes"):
        load_image(p, mpp=1.0)


def test_pixel_limit_follows_memory(monkeypatch):
    monkeypatch.setattr(raster, "_available_memory_b", lambda: 16 * 2**30)
    big = raster.pixel_limit()
    monkeypatch.setattr(raster, "_available_memory_b", lambda: 2 * 2**30)
    small = raster.pixel_limit()
    assert big == pytest.approx(8 * small, rel=1e-6)
    assert small == int(raster.MEMORY_SHARE * 2 * 2**30 / raster.PLAN_BYTES_PER_PIXEL)
    assert raster._available_memory_b() > 0 and raster.MAX_PIXELS >= 1


def test_jp2_within_limit_reads(tmp_path):
    import imagecodecs

    arr = (np.arange(40 * 50) % 200).astype(np.uint8).reshape(40, 50)
    p = tmp_path / "ok.jp2"
    p.write_bytes(imagecodecs.jpeg2k_encode(arr, level=0))
    img = load_image(p, mpp=0.5)
    np.testing.assert_array_equal(img.pixels, arr)
    assert img.georef is None and img.map_georef.px_to_map(np.array([0.0, 0.0]))[0] == -12.25


_PDS3 = """PDS_VERSION_ID = PDS3
RECORD_TYPE = FIXED_LENGTH
RECORD_BYTES = {cols}
FILE_RECORDS = {rows}
^IMAGE = ("{img}", 1)
INCIDENCE_ANGLE = 58.3 <DEG>
SUB_SOLAR_AZIMUTH = {ssa} <DEG>
{north}
OBJECT = IMAGE_MAP_PROJECTION
  MAP_PROJECTION_TYPE = "EQUIRECTANGULAR"
  A_AXIS_RADIUS = 1737.4 <KM>
  B_AXIS_RADIUS = 1737.4 <KM>
  C_AXIS_RADIUS = 1737.4 <KM>
  COORDINATE_SYSTEM_NAME = PLANETOCENTRIC
  POSITIVE_LONGITUDE_DIRECTION = EAST
  CENTER_LATITUDE = 0.0 <DEG>
  CENTER_LONGITUDE = 0.0 <DEG>
  LINE_FIRST_PIXEL = 1
  LINE_LAST_PIXEL = {rows}
  SAMPLE_FIRST_PIXEL = 1
  SAMPLE_LAST_PIXEL = {cols}
  MAP_SCALE = 0.5 <METERS/PIXEL>
  LINE_PROJECTION_OFFSET = 4000.5 <PIXEL>
  SAMPLE_PROJECTION_OFFSET = -1999.5 <PIXEL>
END_OBJECT = IMAGE_MAP_PROJECTION
OBJECT = IMAGE
  LINES = {rows}
  LINE_SAMPLES = {cols}
  SAMPLE_TYPE = UNSIGNED_INTEGER
  SAMPLE_BITS = 8
  BANDS = 1
END_OBJECT = IMAGE
END
"""


@pytest.mark.parametrize("north", [None, 250.0])
def test_pds3_label_scale_crs_and_sun(tmp_path, north):
    rows, cols = 64, 80
    arr = (np.arange(rows * cols) % 251).astype(np.uint8).reshape(rows, cols)
    arr.tofile(tmp_path / "nac.img")
    line = "" if north is None else f"NORTH_AZIMUTH = {north} <DEG>"
    lbl = tmp_path / "nac.lbl"
    lbl.write_text(_PDS3.format(rows=rows, cols=cols, img="nac.img", ssa=35.0, north=line))
    img = load_image(lbl)
    np.testing.assert_array_equal(img.pixels, arr)
    assert img.mpp == 0.5 and img.mpp_from == "pds" and img.georef.crs_wkt is not None
    # Sample offset -1999.5 px: the first pixel's centre at x = 1999.5 * 0.5 + 0.25 ... GDAL's
    # convention; the transform is north up at 0.5 m whatever the offset.
    assert img.georef.north_up and img.georef.pixel_size == (0.5, 0.5)
    sun = img.illumination
    assert sun.sun_elevation_deg == pytest.approx(90.0 - 58.3)
    # PDS azimuths run clockwise from 3 o'clock; north up is 270: 35 - 270 = 125 from north.
    assert sun.sun_azimuth_deg == pytest.approx((35.0 - (270.0 if north is None else north))
                                                % 360.0)
    with pytest.raises(InputError, match="disagrees"):
        load_image(lbl, mpp=1.0)


# ---------------------------------------------------------------------------------------------
# DEMs on the image grid


def _image_georef(tmp_path, rows=200, cols=240, mpp=0.5, origin=ORIGIN_XY_M):
    p = write_raster(tmp_path / "nac.tif", np.full((rows, cols), 90, np.uint8),
                     from_origin(*origin, mpp, mpp))
    return load_image(p)


def _plane(x, y):
    return 1200.0 + 0.05 * (x - ORIGIN_XY_M[0]) - 0.02 * (y - ORIGIN_XY_M[1])


def test_dtm_2m_resampled_onto_half_metre_image(tmp_path):
    img = _image_georef(tmp_path)
    # A 2 m DTM of a tilted plane, larger than the image on every side, posts offset by 0.7 m.
    x0, y0 = ORIGIN_XY_M[0] - 20.7, ORIGIN_XY_M[1] + 19.3
    n_r, n_c = 90, 100
    cx = x0 + (np.arange(n_c) + 0.5) * 2.0
    cy = y0 - (np.arange(n_r) + 0.5) * 2.0
    z = _plane(cx[None, :], cy[:, None]).astype(np.float32)
    dtm = write_raster(tmp_path / "dtm.tif", z, from_origin(x0, y0, 2.0, 2.0), nodata=-3.4e38)
    dem = read_dem(dtm, img.shape, img.mpp, img.georef)
    assert dem.resampled and dem.elevation_m.shape == img.shape and dem.mpp == 0.5
    xy = img.georef.px_to_map(np.stack(np.meshgrid(np.arange(img.shape[1]),
                                                   np.arange(img.shape[0])), axis=-1))
    np.testing.assert_allclose(dem.elevation_m, _plane(xy[..., 0], xy[..., 1]), atol=2e-3)
    assert "resampled onto the image's 240 x 200 at 0.5 m/px" in dem.note
    # The current signature still works, and gives the same grid.
    out, _mpp = load_dem(dtm, img.shape, img.mpp, img.georef)
    np.testing.assert_array_equal(out, dem.elevation_m)


def test_dtm_not_overlapping_is_refused(tmp_path):
    img = _image_georef(tmp_path)
    far = write_raster(tmp_path / "far.tif", np.zeros((50, 50), np.float32),
                       from_origin(ORIGIN_XY_M[0] + 5000.0, ORIGIN_XY_M[1], 2.0, 2.0))
    with pytest.raises(InputError) as err:
        load_dem(far, img.shape, img.mpp, img.georef)
    msg = str(err.value)
    assert msg.startswith(f"--dem {far}: its extent") and "does not overlap the image's" in msg
    assert "\n" not in msg


def test_dtm_in_another_crs_is_refused(tmp_path):
    img = _image_georef(tmp_path)
    other = write_raster(tmp_path / "mars.tif", np.zeros((50, 50), np.float32),
                         from_origin(*ORIGIN_XY_M, 2.0, 2.0), crs="IAU_2015:49910")
    with pytest.raises(InputError, match="its CRS differs from the image's"):
        load_dem(other, img.shape, img.mpp, img.georef)
    # Same CRS, partly overlapping (a quarter of the image): too little of the image covered.
    part = write_raster(tmp_path / "part.tif", np.zeros((25, 30), np.float32),
                        from_origin(*ORIGIN_XY_M, 2.0, 2.0), crs=MOON_EQC)
    with pytest.raises(InputError, match=r"75 % of the image's cells have no DEM height"):
        load_dem(part, img.shape, img.mpp, img.georef)


@pytest.mark.parametrize("bad", [1e30, -3.0e38, 32000.0])
def test_impossible_heights_are_nodata(tmp_path, bad):
    """Issue 11's case: a 5 x 5 patch of an untagged 1e30 m beside the route."""
    rows, cols = np.mgrid[:80, :80]
    z = (0.3 * cols - 0.1 * rows + 1500.0).astype(np.float32)
    dirty = z.copy()
    dirty[30:35, 40:45] = bad
    p = write_raster(tmp_path / "d.tif", dirty, from_origin(0.0, 80.0, 1.0, 1.0), crs=None)
    dem = read_dem(p, (80, 80), 1.0)
    assert dem.impossible_cells == 25 and dem.nodata_cells == 0
    assert f"25 cells with impossible heights (|z| > {MAX_ABS_HEIGHT_M / 1000:g} km)" in dem.note
    assert np.abs(dem.elevation_m - z).max() < 3.0  # filled from the plane around it
    said = []
    load_dem(p, (80, 80), 1.0, log=said.append)
    assert said == [f"--dem {p}: {dem.note}"]


def test_arena_refuses_impossible_heights():
    from sim.arena import TerrainPatch, hfield_data

    z = np.zeros((20, 20), np.float32)
    z[5, 5] = 1e30
    with pytest.raises(InputError, match=r"1 cells beyond \+-25 km are not terrain"):
        TerrainPatch(z, 1.0)
    z[5, 5] = 3.0  # real relief keeps its own range
    hf = hfield_data(TerrainPatch(z, 1.0))
    assert hf.zscale_m == pytest.approx(3.0) and max(hf.userdata) == pytest.approx(1.0)


def test_bad_files_one_line(tmp_path):
    junk = tmp_path / "x.cub"
    junk.write_bytes(b"Object = IsisCube\n garbage")
    with pytest.raises(InputError) as err:
        load_image(junk, mpp=1.0)
    assert str(junk) in str(err.value) and "\n" not in str(err.value)
    t0 = time.perf_counter()
    rot = write_raster(tmp_path / "geo.tif", np.zeros((10, 10), np.uint8),
                       from_origin(25.0, 45.0, 1e-4, 1e-4), crs="IAU_2015:30100")
    with pytest.raises(InputError, match="geographic"):
        load_image(rot)
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize("fmt", ["png", "tif", "jp2"])
def test_truncated_files_refused(tmp_path, fmt):
    """Half a file: GDAL would zero-fill a truncated PNG silently; every format is refused."""
    import cv2
    import imagecodecs
    import tifffile

    a = (np.random.default_rng(0).random((300, 300)) * 255).astype(np.uint8)
    whole = tmp_path / f"whole.{fmt}"
    if fmt == "png":
        cv2.imwrite(str(whole), a)
    elif fmt == "tif":
        tifffile.imwrite(whole, a, compression="zlib")
    else:
        whole.write_bytes(imagecodecs.jpeg2k_encode(a, level=0))
    np.testing.assert_array_equal(load_image(whole, mpp=1.0).pixels, a)
    cut = tmp_path / f"cut.{fmt}"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    with pytest.raises(InputError) as err:
        load_image(cut, mpp=1.0)
    assert str(cut) in str(err.value) and "\n" not in str(err.value)
