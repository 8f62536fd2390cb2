"""What a plan was made from (plan.json ``provenance``), and the check that a world it is
driven on is that one.

A plan on the built-in scene records the scene's seed, its full parameters and the sun of
its image; a plan on an image file records the file's path, size and SHA-256 (and the DEM's
when one was given). ``read_provenance`` checks the recorded object's shape; ``check_scene``,
``check_image_file`` and ``check_dem_file`` refuse a world that is not the plan's with an
``InputError`` saying what differs (a plan driven on another world would give a verdict that
means nothing).
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner.core.errors import InputError

_HEX64 = re.compile(r"[0-9a-f]{64}")
_CHUNK = 1 << 20


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes, hex (read in 1 MiB chunks: bounded memory)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def file_record(path: str | Path) -> dict[str, Any]:
    """A file as provenance: absolute path, size, SHA-256."""
    p = Path(path)
    return {"path": str(p.resolve()), "bytes": p.stat().st_size, "sha256": file_sha256(p)}


def scene_provenance(params: dict[str, Any], sun_elevation_deg: float,
                     sun_azimuth_deg: float) -> dict[str, Any]:
    """Provenance of a plan on the built-in scene of ``params`` (``SceneParams.to_dict``)."""
    return {"builtin_scene": {"seed": int(params["seed"]), "params": params,
                              "sun_elevation_deg": float(sun_elevation_deg),
                              "sun_azimuth_deg": float(sun_azimuth_deg)}}


def image_provenance(path: str | Path, mpp: float, mpp_from: str,
                     dem_path: str | Path | None = None) -> dict[str, Any]:
    """Provenance of a plan on the image file ``path`` (and the DEM it was run with)."""
    out: dict[str, Any] = {"image": {**file_record(path), "mpp": float(mpp),
                                     "mpp_from": mpp_from}}
    if dem_path is not None:
        out["dem"] = file_record(dem_path)
    return out


@dataclass(frozen=True)
class Provenance:
    """plan.json's provenance, checked. ``kind``: ``"builtin_scene"``, ``"image"`` or None
    (not recorded)."""

    kind: str | None
    scene_seed: int | None = None
    scene_params: dict[str, Any] | None = None  # None: an older plan (only the seed)
    sun_elevation_deg: float | None = None
    sun_azimuth_deg: float | None = None
    image: dict[str, Any] | None = None
    dem: dict[str, Any] | None = None


def _fail(where: str, what: str) -> InputError:
    return InputError(f"{where}: {what}")


def _number(v: Any, where: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
            or not lo <= v <= hi:
        raise _fail(where, f"expected a finite number in [{lo:g}, {hi:g}], got {v!r}"[:200])
    return float(v)


def _file(v: Any, where: str) -> dict[str, Any]:
    if not isinstance(v, dict) or not isinstance(v.get("path"), str) or not v["path"]:
        raise _fail(where, "expected an object with the file's path")
    sha = v.get("sha256")
    if sha is not None and not (isinstance(sha, str) and _HEX64.fullmatch(sha)):
        raise _fail(f"{where}.sha256", f"expected 64 hex digits, got {sha!r}"[:200])
    return v


def read_provenance(doc: dict[str, Any], name: str = "plan.json") -> Provenance:
    """The checked provenance of plan.json ``doc``; ``InputError`` naming ``name`` and the
    field on a wrong shape or value."""
    prov = doc.get("provenance")
    where = f"{name}: provenance"
    if prov is None:
        return Provenance(None)
    if not isinstance(prov, dict):
        raise _fail(where, f"expected an object naming the image or scene, got {prov!r}"[:200])
    pit = prov.get("pit_center_px")
    if pit is not None and not (isinstance(pit, list) and len(pit) == 2):
        raise _fail(f"{where}.pit_center_px", "expected null or [col, row]")
    if pit is not None:
        for v in pit:
            _number(v, f"{where}.pit_center_px")
    if "builtin_scene" in prov:
        b = prov["builtin_scene"]
        w = f"{where}.builtin_scene"
        if not isinstance(b, dict):
            raise _fail(w, f"expected an object, got {b!r}"[:200])
        seed = b.get("seed")
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise _fail(f"{w}.seed", f"expected an integer >= 0, got {seed!r}"[:200])
        params = b.get("params")
        if params is not None and not (isinstance(params, dict) and params.get("seed") == seed):
            raise _fail(f"{w}.params", "expected the scene parameters, with the same seed")
        # The sun only shaped the plan's image (the world is the same under any sun).
        elev = b.get("sun_elevation_deg")
        az = b.get("sun_azimuth_deg")
        elev = None if elev is None else _number(elev, f"{w}.sun_elevation_deg", 0.0, 90.0)
        az = None if az is None else _number(az, f"{w}.sun_azimuth_deg", -360.0, 720.0)
        return Provenance("builtin_scene", seed, params, elev, az)
    if "image" in prov:
        img = _file(prov["image"], f"{where}.image")
        if img.get("mpp") is not None:
            _number(img["mpp"], f"{where}.image.mpp", 1e-9)
        dem = _file(prov["dem"], f"{where}.dem") if prov.get("dem") is not None else None
        return Provenance("image", image=img, dem=dem)
    return Provenance(None)


def _differences(want: dict[str, Any], got: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(want) | set(got)):
        a, b = want.get(k), got.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{k}.")
        elif a != b and not (isinstance(a, list | tuple) and isinstance(b, list | tuple)
                             and list(a) == list(b)):
            out.append(f"{prefix}{k} {a!r} vs {b!r}")
    return out


def check_scene(prov: Provenance, scene_dir: str | Path, scene_params: dict[str, Any],
                image_files: list[Path]) -> None:
    """Refuse a scene folder that is not the plan's world: for a built-in-scene plan its
    parameters must be the plan's; for an image plan the folder must hold that image."""
    where = f"--scene {scene_dir}"
    if prov.kind == "builtin_scene":
        want = prov.scene_params if prov.scene_params is not None else {"seed": prov.scene_seed}
        got = {k: scene_params.get(k) for k in want} if prov.scene_params is None \
            else scene_params
        diff = _differences(want, got)
        if diff:
            raise InputError(f"{where}: not the world the plan was made on (plan vs scene: "
                             f"{'; '.join(diff[:3])}{'; ...' if len(diff) > 3 else ''})")
    elif prov.kind == "image" and prov.image is not None and prov.image.get("sha256"):
        sha = prov.image["sha256"]
        if not any(file_sha256(f) == sha for f in image_files if f.is_file()):
            raise InputError(f"{where}: its image differs from the one the plan was made "
                             f"from ({prov.image['path']}, sha256 {sha[:12]}...)")


def check_image_file(prov: Provenance) -> Path:
    """The plan's image file, after checking it is still the one the plan was made from."""
    assert prov.image is not None
    p = Path(prov.image["path"])
    if not p.is_file():
        raise InputError(f"plan.json: provenance.image.path {p}: no such file (the image the "
                         f"plan was made from)")
    sha = prov.image.get("sha256")
    if sha and file_sha256(p) != sha:
        raise InputError(f"plan.json: provenance.image.path {p}: the file changed since the "
                         f"plan was made (sha256 differs)")
    return p


def check_dem_file(prov: Provenance, dem: str | Path | None) -> str | None:
    """The DEM to drive on: ``dem`` (checked against the plan's DEM when it recorded one), or
    the plan's own DEM when none is given."""
    if prov.dem is None:
        return None if dem is None else str(dem)
    sha = prov.dem.get("sha256")
    path = Path(dem) if dem is not None else Path(prov.dem["path"])
    option = "--dem" if dem is not None else "plan.json: provenance.dem.path"
    if not path.is_file():
        raise InputError(f"{option} {path}: no such file")
    if sha and file_sha256(path) != sha:
        raise InputError(f"{option} {path}: not the DEM the plan was made with "
                         f"({prov.dem['path']}, sha256 {sha[:12]}...)")
    return str(path)
