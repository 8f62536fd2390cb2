"""The bad-input corpus: ``build(world, root)`` writes every bad file under ``root`` and
returns ``Case``s, each a full ``rover-mission`` command line that must be refused with exit 2
and one line on stderr, before any work (no folder under logs/).

Families: bad images (hazards, plan, run), bad DEMs (run, simulate), bad mission configs
(plan, run), bad options (every command), plan.json edits (simulate), bad scene folders and
the wrong world (simulate), bad campaign specs and engine options (campaign), and output
folders that cannot or must not be written (every command)."""

from __future__ import annotations

import json
import os
import shutil
import socket
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import tifffile

from bad_inputs.world import World

ISSUE16 = "issue 16 reader"


@dataclass(frozen=True)
class Case:
    name: str
    argv: tuple[str, ...]
    xfail: str | None = None  # a known defect in another engineer's code


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(
        ">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def _png_declaring(cols: int, rows: int) -> bytes:
    """A tiny PNG whose header declares ``cols`` x ``rows`` (its data is one empty chunk)."""
    ihdr = struct.pack(">IIBBBBB", cols, rows, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr)
            + _png_chunk(b"IDAT", zlib.compress(b"\0" * 16)) + _png_chunk(b"IEND", b""))


def _jp2_declaring(cols: int, rows: int) -> bytes:
    """A JPEG2000 (JP2) signature and header box declaring ``cols`` x ``rows``, no codestream
    worth decoding (the issue's 992-byte case)."""
    sig = struct.pack(">I4s", 12, b"jP  ") + b"\r\n\x87\n"
    ftyp = struct.pack(">I4s4sI4s", 20, b"ftyp", b"jp2 ", 0, b"jp2 ")
    ihdr = struct.pack(">I4sIIHBBBB", 22, b"ihdr", rows, cols, 1, 7, 7, 0, 0)
    jp2h = struct.pack(">I4s", 8 + len(ihdr), b"jp2h") + ihdr
    return sig + ftyp + jp2h + b"\0" * 900


def _images(root: Path, world: World, write: bool) -> dict[str, tuple[Path, str | None]]:
    d = root / "images"
    if write:
        d.mkdir()
    good = (world.scene_a / "image.png").read_bytes() if write else b""
    out: dict[str, tuple[Path, str | None]] = {}

    def put(name: str, data: bytes, xfail: str | None = None) -> None:
        if write:
            (d / name).write_bytes(data)
        out[name] = (d / name, xfail)

    put("empty.png", b"")
    put("text.png", b"this is not an image\n")
    put("truncated.png", good[:200])
    put("declares_100k_square.png", _png_declaring(100_000, 100_000))
    put("garbage.tif", b"II*\0" + os.urandom(64))
    put("garbage.jp2", b"\0\0\0\x0cjP  \r\n\x87\n" + b"\xff" * 64)
    put("declares_15k_square.jp2", _jp2_declaring(15_000, 15_000))
    put("image.bmp", b"BM" + b"\0" * 64)
    if write:
        cv2.imwrite(str(d / "tiny_3x3.png"), np.full((3, 3), 100, np.uint8))
        colour = np.zeros((64, 64, 3), np.uint8)
        colour[..., 2] = 255
        cv2.imwrite(str(d / "colour.png"), colour)
        tifffile.imwrite(d / "nan_float.tif", np.full((64, 64), np.nan, np.float32))
        (d / "a_folder.png").mkdir()
    for name in ("tiny_3x3.png", "colour.png", "nan_float.tif", "a_folder.png"):
        out[name] = (d / name, None)
    out["missing.png"] = (d / "missing.png", None)
    return out


def _dems(root: Path, write: bool) -> dict[str, tuple[Path, str | None]]:
    d = root / "dems"
    if write:
        d.mkdir()
        (d / "text.tif").write_text("not a DEM\n")
        (d / "empty.tif").write_bytes(b"")
        tifffile.imwrite(d / "no_scale_3x3.tif", np.zeros((3, 3), np.float32))
    return {name: (d / name, None)
            for name in ("text.tif", "empty.tif", "no_scale_3x3.tif", "missing.tif")}


CONFIGS = {
    "requirement_inf": "requirement_m = inf\n",
    "requirement_nan": "requirement_m = nan\n",
    "requirement_negative": "requirement_m = -100.0\n",
    "requirement_string": 'requirement_m = "far"\n',
    "band_outer_inf": "[band]\nouter_m = inf\n",
    "band_not_table": "band = 3\n",
    "sa_step_inf": "[sa]\nstep_m = inf\n",
    "candidates_zero": "[band]\ncandidates = 0\n",
    "unknown_key": "speed_of_light = 3e8\n",
    "bad_optimizer": 'optimizer = "telepathy"\n',
    "not_toml": "requirement_m = = 5\n[[[\n",
    "binary": "\x00\x01\x02\xff",
}

SPECS = {
    "workers_two": '[run]\nworkers = "two"\n',
    "workers_float": "[run]\nworkers = 2.5\n",
    "timeout_string": '[run]\ntimeout_s = "long"\n',
    "scheduler_number": "[run]\nscheduler = 5\n",
    "scheduler_garbage": '[run]\nscheduler = "not an address"\n',
    "grid_not_table": "grid = 3\n",
    "scene_seeds_strings": '[grid]\nscene_seeds = ["a", "b"]\n',
    "scene_seeds_fraction": "[grid]\nscene_seeds = [1.5]\n",
    "rock_k_nan": "[grid]\nrock_k = [nan]\n",
    "draws_zero": "[grid]\ndraws = 0\n",
    "mpp_nan": "[scene]\nmpp = nan\n",
    "mission_requirement_inf": "[mission]\nrequirement_m = inf\n",
    "sim_unknown": "[sim]\nwarp_drive = true\n",
    "unknown_table": "[weather]\nrain = 1\n",
    "not_toml": "[grid\n",
}


def _set(doc: dict, dotted: str, value: object) -> None:
    node = doc
    *head, last = dotted.split(".")
    for k in head:
        node = node[k]
    node[last] = value


_PLAN_FILES = ("not_json", "empty", "raster_garbage", "raster_missing", "raster_symlink_out",
               "raster_truncated")


def _plans(root: Path, world: World, write: bool) -> dict[str, Path]:
    """plan.json edits of the image plan, each in its own folder."""
    edits, special = _plan_edits()
    names = [*edits, *special, "nested_200k", *_PLAN_FILES]
    out = {name: root / "plans" / name for name in names}
    out["no_plan_here"] = root / "plans" / "no_plan_here"
    if write:
        _write_plans(root, world, edits, special)
    return out


def _plan_edits() -> tuple[dict[str, tuple[str | None, object]], dict[str, object]]:
    edits: dict[str, object] = {
        "requirement_negative": ("config.requirement_m", -100),
        "polyline_zero": ("lengths_m.polyline", 0),
        "polyline_negative": ("lengths_m.polyline", -1),
        "schema_999": ("schema_version", 999),
        "schema_string": ("schema_version", "one"),
        "schema_float": ("schema_version", 2.0),
        "schema_true": ("schema_version", True),
        "rover_map_string": ("rover_map", "x"),
        "rover_map_elsewhere": ("rover_map", {"file": "../../etc/passwd"}),
        "raster_escapes": ("rasters.rover_map.file", "../image_plan/rover_map.png"),
        "raster_absolute": ("rasters.rover_map.file", "/etc/passwd"),
        "provenance_string": ("provenance", "builtin_scene"),
        "provenance_image_number": ("provenance.image", 7),
        "provenance_sha_garbage": ("provenance.image.sha256", "xyz"),
        "provenance_image_other_file": ("provenance.image.sha256", "0" * 64),
        "frame_mpp_nan": ("frame.mpp", float("nan")),
        "frame_mpp_inf": ("frame.mpp", float("inf")),
        "frame_shape_huge": ("frame.shape_rows_cols", [10**9, 10**9]),
        "seed_negative": ("seed", -1),
        "lz_string": ("lz.px", "here"),
        "config_not_object": ("config", [1, 2]),
        "document_list": (None, [1, 2, 3]),
    }
    special = {
        "waypoint_nan": lambda doc: doc["waypoints"]["px"][1].__setitem__(0, float("nan")),
        "waypoint_inf": lambda doc: doc["waypoints"]["px"][0].__setitem__(1, float("inf")),
    }
    return edits, special


def _write_plans(root: Path, world: World, edits: dict, special: dict) -> None:
    base = json.loads((world.image_plan / "plan.json").read_text())
    for name, (field, value) in edits.items():
        d = root / "plans" / name
        shutil.copytree(world.image_plan, d)
        doc = json.loads(json.dumps(base))
        if field is None:
            doc = value
        else:
            _set(doc, field, value)
        (d / "plan.json").write_text(json.dumps(doc))  # NaN and Infinity as JSON allows
    for name, edit in special.items():
        d = root / "plans" / name
        shutil.copytree(world.image_plan, d)
        doc = json.loads(json.dumps(base))
        edit(doc)
        (d / "plan.json").write_text(json.dumps(doc))
    # 200,000 deep
    d = root / "plans" / "nested_200k"
    shutil.copytree(world.image_plan, d)
    text = json.dumps(base)
    (d / "plan.json").write_text(text[:-1] + ', "x": ' + "[" * 200_000 + "]" * 200_000 + "}")
    # not JSON, empty, a raster that is not a PNG, a raster missing, a symlink out
    for name in _PLAN_FILES:
        shutil.copytree(world.image_plan, root / "plans" / name)
    (root / "plans" / "not_json" / "plan.json").write_text("{not json")
    (root / "plans" / "empty" / "plan.json").write_text("")
    (root / "plans" / "raster_garbage" / "rover_map.png").write_bytes(b"garbage")
    (root / "plans" / "raster_missing" / "pit_mask.png").unlink()
    link = root / "plans" / "raster_symlink_out" / "rover_map.png"
    link.unlink()
    link.symlink_to(world.image_plan / "rover_map.png")
    trunc = root / "plans" / "raster_truncated" / "hazard_mask.png"
    trunc.write_bytes(trunc.read_bytes()[:60])


def _scenes(root: Path, world: World, write: bool) -> dict[str, Path]:
    names = ("empty_folder", "bad_rock_row", "rock_row_nan", "params_garbage",
             "elevation_missing", "image_truncated", "truth_wrong_shape", "elevation_garbage",
             "rocks_binary")
    out = {name: root / "scenes" / name for name in names}
    out["other_world"] = world.scene_b
    if not write:
        return out
    (root / "scenes" / "empty_folder").mkdir(parents=True)
    for name in names[1:]:
        shutil.copytree(world.scene_a, root / "scenes" / name)
    rocks = root / "scenes" / "bad_rock_row" / "rocks.csv"
    lines = rocks.read_text().splitlines()
    lines.insert(2, "1.0,2.0,three,,")
    rocks.write_text("\n".join(lines) + "\n")
    rocks = root / "scenes" / "rock_row_nan" / "rocks.csv"
    lines = rocks.read_text().splitlines()
    lines[1] = ",".join(["nan"] * len(lines[0].split(",")))
    rocks.write_text("\n".join(lines) + "\n")
    (root / "scenes" / "params_garbage" / "params.json").write_text("[1, 2")
    (root / "scenes" / "elevation_missing" / "elevation.tif").unlink()
    img = root / "scenes" / "image_truncated" / "image.png"
    img.write_bytes(img.read_bytes()[:500])
    truth = root / "scenes" / "truth_wrong_shape" / "truth.json"
    truth.write_text(json.dumps({**json.loads(truth.read_text()), "mounds": 3}))
    (root / "scenes" / "elevation_garbage" / "elevation.tif").write_text("not a tiff")
    (root / "scenes" / "rocks_binary" / "rocks.csv").write_bytes(b"x,y\n\xff\xfe\x00\n")
    return out


def build(world: World, root: Path, write: bool = True) -> list[Case]:
    """The corpus under ``root``: its cases (names unique, the same with or without
    ``write``), and with ``write`` its files (``world`` must exist then)."""
    a_file = root / "a_file"
    if write:
        root.mkdir(parents=True, exist_ok=True)
        a_file.write_text("x")
    cases: list[Case] = []

    def add(name: str, *argv: object, xfail: str | None = None) -> None:
        cases.append(Case(name, tuple(str(a) for a in argv), xfail))

    out = root / "out"  # a fresh folder for cases that must fail before writing
    img = world.scene_a / "image.png"
    dem_good = world.scene_a / "elevation.tif"
    mission = ("--config", world.config)

    for name, (path, xf) in _images(root, world, write).items():
        if name != "tiny_3x3.png":  # detection on 3 x 3 pixels is legitimate (no hazards)
            add(f"hazards-image-{name}", "hazards", path, "--mpp", 1, "--out", out / "h",
                xfail=xf)
        add(f"plan-image-{name}", "plan", path, "--mpp", 1, *mission, "--out", out / "p",
            xfail=xf)
        add(f"run-image-{name}", "run", path, "--mpp", 1, *mission, "--dem", dem_good,
            "--out", out / "r", xfail=xf)
    for name, (path, xf) in _dems(root, write).items():
        add(f"run-dem-{name}", "run", img, "--mpp", 1, *mission, "--dem", path,
            "--out", out / "r", xfail=xf)
        add(f"simulate-dem-{name}", "simulate", world.image_plan, "--dem", path,
            "--out", out / "s", xfail=xf)
    cdir = root / "configs"
    if write:
        cdir.mkdir()
    for name, text in CONFIGS.items():
        p = cdir / f"{name}.toml"
        if write:
            p.write_bytes(text.encode() if name != "binary" else b"\x00\x01\x02\xff")
        add(f"plan-config-{name}", "plan", img, "--mpp", 1, "--config", p, "--out", out / "p")
        add(f"run-config-{name}", "run", "--config", p, "--out", out / "r")
    add("plan-config-missing", "plan", "--config", cdir / "missing.toml")
    sdir = root / "specs"
    if write:
        sdir.mkdir()
    for name, text in SPECS.items():
        p = sdir / f"{name}.toml"
        if write:
            p.write_text(text)
        add(f"campaign-spec-{name}", "campaign", "--spec", p, "--dry-run")
    add("campaign-spec-missing", "campaign", "--spec", sdir / "missing.toml", "--dry-run")
    for name, path in _plans(root, world, write).items():
        add(f"simulate-plan-{name}", "simulate", path, "--scene", world.scene_a,
            "--out", out / "s")
    for name, path in _scenes(root, world, write).items():
        add(f"simulate-scene-{name}", "simulate", world.image_plan, "--scene", path,
            "--out", out / "s")
    add("simulate-builtin-plan-other-scene", "simulate", world.scene_plan, "--scene",
        world.scene_b, "--out", out / "s")
    changed = root / "changed_image"
    if write:  # the plan's image path now names another image (same grid)
        shutil.copytree(world.image_plan, changed)
        doc = json.loads((changed / "plan.json").read_text())
        other = root / "other_image.png"
        shutil.copy(world.scene_b / "image.png", other)
        doc["provenance"]["image"]["path"] = str(other)
        (changed / "plan.json").write_text(json.dumps(doc))
    add("simulate-plan-image-changed", "simulate", changed, "--out", out / "s")

    options = {
        "scene": [("seed-negative", "--seed", -1), ("seed-huge", "--seed", 10**20),
                  ("seed-word", "--seed", "zero"), ("mpp-nan", "--mpp", "nan"),
                  ("mpp-zero", "--mpp", 0), ("extent-huge", "--extent", 1e12),
                  ("extent-inf", "--extent", "inf"), ("sun-95", "--sun-elevation", 95),
                  ("sun-nan", "--sun-elevation", "nan"), ("off-nadir-80", "--off-nadir", 80),
                  ("bogus-option", "--bogus")],
        "hazards": [("mpp-negative", img, "--mpp", -1), ("mpp-nan", img, "--mpp", "nan"),
                    ("sun-azimuth-nan", img, "--mpp", 1, "--sun-azimuth", "nan"),
                    ("sun-elevation-inf", img, "--mpp", 1, "--sun-elevation", "inf"),
                    ("sun-elevation-120", img, "--mpp", 1, "--sun-elevation", 120),
                    ("max-diameter-nan", img, "--mpp", 1, "--max-diameter", "nan"),
                    ("min-over-max", img, "--mpp", 1, "--min-diameter", 1e12),
                    ("no-image",)],
        "plan": [("seed-negative", "--seed", -1), ("seed-huge", "--seed", 2**64),
                 ("scene-seed-negative", "--scene-seed", -3),
                 ("sun-azimuth-nan", "--sun-azimuth", "nan"),
                 ("sun-elevation-inf", "--sun-elevation", "inf"),
                 ("pit-center-nan", img, "--mpp", 1, "--pit-center", "1,nan"),
                 ("pit-center-word", img, "--mpp", 1, "--pit-center", "middle"),
                 ("both-pit-centres", img, "--mpp", 1, "--pit-center", "1,2",
                  "--pit-center-m", "3,4"),
                 ("mpp-without-image", "--mpp", 1), ("mpp-inf", img, "--mpp", "inf"),
                 ("optimizer-unknown", "--optimizer", "telepathy")],
        "run": [("seed-negative", "--seed", -1), ("hidden-rocks-negative", "--hidden-rocks",
                                                  -2),
                ("dem-missing", img, "--mpp", 1, "--dem", root / "nope.tif"),
                ("sun-nan", "--sun-elevation", "nan")],
        "simulate": [("seed-negative", world.image_plan, "--seed", -5),
                     ("hidden-rocks-negative", world.image_plan, "--hidden-rocks", -1),
                     ("scene-missing", world.image_plan, "--scene", root / "nope"),
                     ("sun-nan", world.image_plan, "--sun-elevation", "nan")],
        "campaign": [("draws-zero", "--draws", 0, "--dry-run"),
                     ("draws-word", "--draws", "many", "--dry-run"),
                     ("workers-negative", "--workers", -1, "--dry-run"),
                     ("timeout-nan", "--timeout-s", "nan", "--dry-run"),
                     ("rock-k-nan", "--rock-k", "nan", "--dry-run"),
                     ("band-one-number", "--band", "100", "--dry-run"),
                     ("replay-sample-2", "--replay-sample", 2, "--dry-run"),
                     ("retry-negative", "--retry", -1, "--dry-run"),
                     ("scheduler-garbage", "--scheduler", "not an address", "--dry-run"),
                     ("scheduler-no-port", "--scheduler", "tcp://localhost", "--dry-run"),
                     ("scheduler-refused", "--scheduler", "tcp://127.0.0.1:9",
                      "--extent-m", 512, "--out", out / "c1"),
                     ("tls-without-scheduler", "--tls-ca-file", a_file, "--tls-cert", a_file,
                      "--tls-key", a_file, "--dry-run"),
                     ("tls-scheduler-no-certs", "--scheduler", "tls://127.0.0.1:8786",
                      "--dry-run"),
                     ("draws-and-seeds", "--draws", 2, "--draw-seeds", "1,2", "--dry-run")],
        "bench": [("images-zero", "table1", "--images", 0),
                  ("workers-zero", "table1", "--workers", 0),
                  ("no-bench",), ("unknown-bench", "table9")],
    }
    for command, opts in options.items():
        for name, *argv in opts:
            add(f"{command}-option-{name}", command, *argv)
    add("unknown-command", "teleport")
    # Output folders: under a file, or a file itself, for every command that writes one.
    for command, argv in (("scene", ()), ("hazards", (img, "--mpp", 1)),
                          ("plan", (img, "--mpp", 1, *mission)), ("run", mission),
                          ("simulate", (world.image_plan, "--scene", world.scene_a)),
                          ("campaign", ("--extent-m", 512)),
                          ("bench", ("table1", "--small"))):
        add(f"{command}-out-under-a-file", command, *argv, "--out", a_file / "sub")
        if command not in ("bench", "campaign"):
            add(f"{command}-out-is-a-file", command, *argv, "--out", a_file)
    add("bench-docs-under-a-file", "bench", "table1", "--small", "--docs", a_file / "docs")
    # Stale outputs (an earlier run's files): refused without --overwrite.
    for command, argv, stale in (
            ("hazards", (img, "--mpp", 1), "hazards.geojson"),
            ("plan", (img, "--mpp", 1, *mission), "plan.json"),
            ("run", (img, "--mpp", 1, *mission, "--dem", dem_good), "report.json"),
            ("simulate", (world.image_plan, "--scene", world.scene_a), "mission.rrd")):
        d = root / "stale" / command
        if write:
            d.mkdir(parents=True)
            (d / stale).write_text("{}")
        add(f"{command}-out-stale", command, *argv, "--out", d)
    # A folder in use (its lock held by another live process: this one's parent).
    busy = root / "busy"
    if write:
        busy.mkdir()
        (busy / ".rover-mission.lock").write_text(json.dumps(
            {"pid": os.getppid(), "host": socket.gethostname(), "command": "rover-mission run"}))
    for command, argv in (("plan", (img, "--mpp", 1, *mission)),
                          ("campaign", ("--extent-m", 512)),
                          ("hazards", (img, "--mpp", 1))):
        add(f"{command}-out-locked", command, *argv, "--out", busy)
    names = [c.name for c in cases]
    assert len(names) == len(set(names)), "corpus case names must be unique"
    return cases
