"""Hazard detection measured where the answer is known: 12 real LRO NAC tiles and a Mars HRSC
tile against their hand labels, and the built-in scene against its truth at seven suns; the
sun elevation estimate against the scene's truth; the resolution limit. Writes
``docs/detection.md`` and prints the headline figures.

    .venv/bin/python bench/bench_detection_real.py [--out docs/detection.md]
        [--scene-seeds 0,1,2] [--quick] [--calibrate] [--plans]
    .venv/bin/python bench/bench_detection_real.py --summary [--scene-seeds 0,5]
        [--suns 10,15,20,30,45] [--extent-m 1280]

``--summary`` writes nothing: it prints, per scene seed and given sun, the recall of the truth
hazards of 2 m and more (all, 2-3 m, >= 3 m) and the ground marked over the truth hazards'
share on a square crop of ``--extent-m`` metres (the scene's own tuning runs use 1280 m), and
for the 12 NAC tiles the mean share marked and the pooled fresh recall, chance and lift
(labels of 8 px and more, the sun estimated as in the tables).

Real images (found with ``sim.datasets.shared_path``): a labelled crater is *fresh* when it
casts a shadow (``planner.orbital.hazards.scoring.shadowed_boxes``: its box's 5th-percentile
grey under 0.35 of the plain around it), else *degraded*. Recall counts a crater found when a
marked cell lies in its disc (``evaluate_detection``); *chance* is the same recall with the
labels mirrored through the tile centre (what the map's coverage alone scores), and the
*lift* is recall minus chance, pooled over the labels. Craters under 8 px (4 m) were not
labelled on NAC, so recall counts labels of 8 px and more. The detector's settings were tuned
on the even-numbered NAC tiles (by name: 1st, 3rd, ...) and on the scene's seed 0 at 10-45 deg;
the odd ones are held out (``tests/test_detection.py`` asserts on them).

Built-in scene: truth hazards of 2 m and more, the pit left out (``planner.orbital.pit``'s job):
recall, and the ground marked against the truth hazards' share. ``--calibrate`` prints the grid
the shadow settings were chosen from.

Plans: the cases that gave "no plan" before (Table I's sun 20 and sun 30 azimuth 215 on the
default scene; scene seeds 1-8 at sun 20 and 40 deg, azimuth 135), each planned from its image
as ``sim.studies.experiment`` does (the elevation given, the azimuth estimated, the field
optimiser). ``--plans`` makes only that section and replaces it in ``--out``.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.core.atomic import atomic_write_text
from planner.orbital.hazards import (
    HazardParams,
    detect_hazards,
    evaluate_detection,
    mirrored,
    read_box_labels,
    shadowed_boxes,
)
from planner.orbital.hazards.resolution import RESOLVE_PX
from sim.datasets import LRO_NAC, MARS_HRSC, shared_path

REPO = Path(__file__).resolve().parents[1]
COMMAND = ".venv/bin/python bench/bench_detection_real.py"
NAC_MPP = 0.5
MARS_MPP = 12.5
MIN_LABEL_PX = 8.0  # NAC craters under 4 m were not labelled
SIZE_BINS_M = (4.0, 8.0, 16.0, 32.0, 1e9)
SUNS = (10, 15, 20, 30, 45, 60, 75)
SCENE_AZ = 125.0


class Tally:
    """Pooled recall of labels and of their mirrored twins."""

    def __init__(self) -> None:
        self.hit = self.chance = self.n = 0

    def add(self, occ: np.ndarray, centres: np.ndarray, diam: np.ndarray,
            sel: np.ndarray) -> None:
        s = evaluate_detection(occ, centres, diam, recall_mask=sel)
        c = evaluate_detection(occ, mirrored(centres, occ.shape), diam, recall_mask=sel)
        self.hit += s.n_truth_detected
        self.chance += c.n_truth_detected
        self.n += s.n_truth

    def cells(self) -> str:
        if not self.n:
            return "- | - | - | 0"
        r, c = self.hit / self.n, self.chance / self.n
        return f"{r:.3f} | {c:.3f} | {r - c:+.3f} | {self.n}"


def fmt_sun(sun) -> str:
    def one(v, src):
        return "unknown" if v is None else f"{v:.0f} ({src})"
    return (f"{one(sun.sun_elevation_deg, sun.elevation_source)} / "
            f"{one(sun.sun_azimuth_deg, sun.azimuth_source)}")


def nac_tiles() -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]]:
    out = []
    for i, png in enumerate(sorted(shared_path(LRO_NAC).glob("*.png"))):
        img = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
        centres, diam, boxes = read_box_labels(png.with_suffix(".txt"))
        out.append((png.name.split("_")[0], img, centres, diam, shadowed_boxes(img, boxes),
                    i % 2 == 0))
    return out


def mars_tile() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    d = shared_path(MARS_HRSC)
    img = cv2.imread(str(d / "image.png"), cv2.IMREAD_UNCHANGED)
    lab = np.loadtxt(d / "craters.csv", delimiter=",", skiprows=1)  # x_px, y_px, d_px
    boxes = np.stack([lab[:, 0] - lab[:, 2] / 2, lab[:, 1] - lab[:, 2] / 2, lab[:, 2],
                      lab[:, 2]], axis=1)
    return img, lab[:, :2], lab[:, 2], shadowed_boxes(img, boxes)


def real_section(name, tiles, mpp, lines, params=None) -> dict:
    """Per-tile and pooled table for labelled tiles; returns the headline figures."""
    p = params or HazardParams()
    lines += ["| tile | tuned | sun elev / az (deg) | marked | shadow | fresh recall | chance | "
              "lift | n | degraded recall | n |", "|" + " --- |" * 11]
    fresh_all, all_all, degr_all = Tally(), Tally(), Tally()
    bins = {k: (Tally(), Tally()) for k in range(len(SIZE_BINS_M) - 1)}
    marked, times = [], []
    for tile, img, centres, diam, fresh, tuned in tiles:
        t0 = time.perf_counter()
        hm = detect_hazards(img, mpp, p)
        times.append(time.perf_counter() - t0)
        occ = hm.occupancy
        big = diam >= MIN_LABEL_PX
        f, dg = Tally(), Tally()
        f.add(occ, centres, diam, big & fresh)
        dg.add(occ, centres, diam, big & ~fresh)
        for t, sel in ((fresh_all, big & fresh), (degr_all, big & ~fresh), (all_all, big)):
            t.add(occ, centres, diam, sel)
        d_m = diam * mpp
        for k in bins:
            sel = big & (d_m >= SIZE_BINS_M[k]) & (d_m < SIZE_BINS_M[k + 1])
            bins[k][0].add(occ, centres, diam, sel & fresh)
            bins[k][1].add(occ, centres, diam, sel & ~fresh)
        shadow = float((img < 0.35 * cv2.blur(cv2.medianBlur(img, 25), (31, 31))).mean())
        marked.append(occ.mean())
        dr = dg.hit / dg.n if dg.n else float("nan")
        lines.append(f"| {tile} | {'yes' if tuned else 'no'} | {fmt_sun(hm.sun)} | "
                     f"{occ.mean():.3f} | {shadow:.3f} | {f.cells()} | {dr:.3f} | {dg.n} |")
    dr = degr_all.hit / max(degr_all.n, 1)
    lines += [f"| **all** | | | **{np.mean(marked):.3f}** | | **{fresh_all.cells()}** | "
              f"**{dr:.3f}** | {degr_all.n} |", ""]
    lines += [f"{name} by crater size (labels of {MIN_LABEL_PX:g} px and more):", "",
              "| diameter | fresh recall | chance | lift | n | degraded recall | chance | lift "
              "| n |", "|" + " --- |" * 9]
    for k, (fb, db) in bins.items():
        hi = SIZE_BINS_M[k + 1]
        label = f"{SIZE_BINS_M[k]:g}-{hi:g} m" if hi < 1e8 else f">= {SIZE_BINS_M[k]:g} m"
        lines.append(f"| {label} | {fb.cells()} | {db.cells()} |")
    lines += ["", f"All labels: recall, chance, lift, n = {all_all.cells()}; detection "
              f"{np.median(times):.2f} s a tile (median).", ""]
    fr, fc = fresh_all.hit / max(fresh_all.n, 1), fresh_all.chance / max(fresh_all.n, 1)
    return {"fresh": fr, "chance": fc, "lift": fr - fc, "marked": float(np.mean(marked)),
            "degraded": dr, "all": all_all.hit / max(all_all.n, 1)}


def guessed_suns(tiles, lines) -> dict:
    lines += ["Fresh recall, pooled, with the sun elevation estimated or guessed (the old "
              "steep-wall test swung from 0.49 at 20 deg to 0.85 at 45 deg):", "",
              "| elevation | fresh recall | chance | marked |", "| --- | --- | --- | --- |"]
    out = {}
    for elev in (None, 10.0, 20.0, 30.0, 45.0, 60.0):
        t, marked = Tally(), []
        for _, img, centres, diam, fresh, _ in tiles:
            hm = detect_hazards(img, NAC_MPP, HazardParams(sun_elevation_deg=elev))
            t.add(hm.occupancy, centres, diam, fresh & (diam >= MIN_LABEL_PX))
            marked.append(hm.occupancy.mean())
        out[elev] = t.hit / t.n
        lines.append(f"| {'estimated' if elev is None else f'{elev:g} deg'} | "
                     f"{t.hit / t.n:.3f} | {t.chance / t.n:.3f} | {np.mean(marked):.3f} |")
    lines.append("")
    return out


def scene_truth(scene):
    hz = [h for h in scene.hazards if h.kind != "pit"]
    centres = np.array([[h.col, h.row] for h in hz])
    diam = np.array([h.diameter_m for h in hz]) / scene.frame.mpp
    pit = np.zeros(scene.frame.shape, np.uint8)
    cv2.fillPoly(pit, [np.round(scene.pit.outline_px).astype(np.int32)], 1)
    pit = pit.astype(bool)
    return centres, diam, pit, float((scene.hazard_mask & ~pit).mean())


def bare_mser(img8: np.ndarray) -> float:
    t0 = time.perf_counter()
    m = cv2.MSER_create(delta=4, min_area=1, max_area=31416)
    m.setPass2Only(True)
    m.detectRegions(img8)
    return time.perf_counter() - t0


def scene_section(seeds, lines) -> dict:
    from sim.scene import SceneParams, generate_scene, render_orbital

    lines += ["| sun (deg) | elevation | estimated (deg) | recall | 2-3 m | >= 3 m | marked / "
              "truth | detect (s) | / 1 MSER pass |", "|" + " --- |" * 9]
    errors: dict[int, list[float]] = {e: [] for e in SUNS}
    head = {}
    for seed in seeds:
        scene = generate_scene(SceneParams(seed=seed))
        centres, diam, pit, cover = scene_truth(scene)
        big = diam * scene.frame.mpp >= 2.0
        small = big & (diam * scene.frame.mpp < 3.0)
        for e in SUNS:
            image = render_orbital(scene, sun_elevation_deg=float(e), sun_azimuth_deg=SCENE_AZ)
            for given in ((True, False) if seed == seeds[0] else (False,)):
                p = HazardParams(sun_elevation_deg=float(e) if given else None)
                t0 = time.perf_counter()
                hm = detect_hazards(image, scene.frame.mpp, p, exclude=pit)
                dt = time.perf_counter() - t0
                est = hm.sun.sun_elevation_deg
                if not given and est is not None:
                    errors[e].append(est - e)
                if seed != seeds[0]:
                    continue
                s = evaluate_detection(hm.occupancy, centres, diam, recall_mask=big)
                s2 = evaluate_detection(hm.occupancy, centres, diam, recall_mask=small)
                s3 = evaluate_detection(hm.occupancy, centres, diam, recall_mask=big & ~small)
                ratio = float((hm.occupancy & ~pit).mean()) / cover
                per_pass = f"{dt / bare_mser(image):.1f}" if given else ""
                lines.append(f"| {e} | {'given' if given else 'estimated'} | "
                             f"{'-' if est is None else f'{est:.1f}'} | {s.recall:.3f} | "
                             f"{s2.recall:.3f} | {s3.recall:.3f} | {ratio:.2f} | {dt:.1f} | "
                             f"{per_pass} |")
                head[(e, given)] = (s.recall, ratio)
            print(f"  scene seed {seed} sun {e}: done", flush=True)
    lines += ["", f"Truth hazards' share of the ground, pit left out: {cover:.4f} (seed "
              f"{seeds[0]}).", "", f"Sun elevation estimate against the truth over scene seeds "
              f"{', '.join(map(str, seeds))} (azimuth {SCENE_AZ:g} deg):", "",
              "| sun (deg) | estimates | mean error (deg) | max abs error (deg) |",
              "| --- | --- | --- | --- |"]
    for e in SUNS:
        err = np.array(errors[e])
        if len(err):
            lines.append(f"| {e} | {len(err)} of {len(seeds)} | {err.mean():+.1f} | "
                         f"{np.abs(err).max():.1f} |")
        else:
            lines.append(f"| {e} | 0 of {len(seeds)} (unknown: no shadow, no dark wall) | - | - |")
    lines.append("")
    return {"head": head, "errors": errors}


def resolution_section(lines) -> None:
    """Recall by size in pixels on the scene rendered at 2 m/px: where detection starts."""
    from sim.scene import SceneParams, generate_scene, render_orbital

    scene = generate_scene(SceneParams(seed=0, mpp=2.0))
    centres, diam, pit, _ = scene_truth(scene)
    lines += [f"Recall by size in pixels, the scene at 2 m/px (sun given; "
              f"``RESOLVE_PX`` = {RESOLVE_PX}):", "",
              "| sun (deg) | 1-2 px | 2-3 px | >= 3 px |", "| --- | --- | --- | --- |"]
    for e in (30, 60):
        image = render_orbital(scene, sun_elevation_deg=float(e), sun_azimuth_deg=SCENE_AZ)
        hm = detect_hazards(image, 2.0, HazardParams(sun_elevation_deg=float(e)), exclude=pit)
        cells = []
        for lo, hi in ((1, 2), (2, 3), (3, 1e9)):
            sel = (diam >= lo) & (diam < hi)
            s = evaluate_detection(hm.occupancy, centres, diam, recall_mask=sel)
            cells.append(f"{s.recall:.3f} ({s.n_truth})")
        lines.append(f"| {e} | {' | '.join(cells)} |")
    lines.append("")


PLAN_CASES = ((0, 20, 125), (0, 30, 215),
              *((s, e, 135) for s in range(1, 9) for e in (20, 40)))
PLANS_HEADING = "## Plans where the truth allows one"


def plans_section(lines) -> int:
    """Plan each of ``PLAN_CASES`` from its image; returns how many failed."""
    from planner.config import MissionConfig
    from planner.core.errors import InputError
    from planner.core.illumination import Illumination
    from planner.mission import plan_on_map
    from planner.site import detect_site
    from sim.scene import SceneParams, generate_scene, render_orbital

    cfg = MissionConfig()
    lines += [PLANS_HEADING, "",
              "Cases that gave \"no plan\" before, each planned from its image (elevation "
              "given, azimuth estimated, field optimiser, candidate seed 0; "
              f"`{COMMAND} --plans`):", "",
              "| scene seed | sun elev / az (deg) | result | rim goals | LZ (col, row) | "
              "goal (col, row) | length (m) |", "|" + " --- |" * 7]
    failed, scenes = 0, {}
    for seed, e, az in PLAN_CASES:
        scene = scenes.setdefault(seed, generate_scene(SceneParams(seed=seed)))
        image = render_orbital(scene, sun_elevation_deg=float(e), sun_azimuth_deg=float(az))
        try:
            site = detect_site(image, scene.frame.mpp,
                               Illumination(float(e), cfg.illumination.sun_azimuth_deg),
                               cfg.hazards, pit=cfg.pit)
            plan = plan_on_map(site, cfg.replace(optimizer="field"), 0)
        except InputError as exc:
            failed += 1
            lines.append(f"| {seed} | {e} / {az} | no plan: {exc} | - | - | - | - |")
        else:
            lz, goal = plan.lz_rc, plan.goal_rc
            lines.append(f"| {seed} | {e} / {az} | plan | {len(plan.rim_goals_rc)} | "
                         f"{lz[1]}, {lz[0]} | {goal[1]}, {goal[0]} | {plan.length_m:.0f} |")
        print(f"  plan: scene seed {seed} sun {e} az {az}: {lines[-1]}", flush=True)
    lines += ["", f"{len(PLAN_CASES) - failed} of {len(PLAN_CASES)} plan.", ""]
    return failed


def replace_section(path: Path, section: list[str]) -> None:
    """Put ``section`` (starting with its heading) in place of the same one in ``path``
    (before the closing "Whole run" line when it is new)."""
    old = path.read_text().splitlines() if path.exists() else []
    start = next((i for i, ln in enumerate(old) if ln == section[0]), None)
    if start is None:
        start = end = next((i for i, ln in enumerate(old) if ln.startswith("Whole run")),
                           len(old))
    else:
        end = next((i for i in range(start + 1, len(old))
                    if old[i].startswith("## ") or old[i].startswith("Whole run")), len(old))
    atomic_write_text(path, "\n".join(old[:start] + section + old[end:]) + "\n")


FIRST_TABLE = "## LRO NAC, 12 tiles at 0.5 m/px"


def with_notes_kept(path: Path, lines: list[str]) -> list[str]:
    """``lines`` (a whole generated document) with the hand-written sections of the one at
    ``path`` kept: those between its introduction and its first generated table, where each
    round records what it measured by hand. A full run rewrites the tables, never the notes."""
    old = path.read_text().splitlines() if path.exists() else []
    first = next((i for i, ln in enumerate(old) if ln.startswith("## ")), None)
    table = next((i for i, ln in enumerate(old) if ln == FIRST_TABLE), None)
    if first is None or table is None or first >= table:
        return lines
    at = lines.index(FIRST_TABLE)
    return lines[:at] + old[first:table] + lines[at:]


def calibrate() -> None:
    """The grid the shadow settings were chosen from: tuning tiles and the scene's seed 0."""
    from sim.scene import SceneParams, generate_scene, render_orbital

    tiles = [t for t in nac_tiles() if t[5]]
    scene = generate_scene(SceneParams(seed=0, extent_m=1280.0))
    centres, diam, pit, cover = scene_truth(scene)
    images = {e: render_orbital(scene, sun_elevation_deg=float(e), sun_azimuth_deg=SCENE_AZ)
              for e in (10, 20, 30, 45)}
    grid = {"shadow_ratio": (0.25, 0.3, 0.35), "rim_min_ratio": (0.9, 1.1, 1.2)}
    for vals in itertools.product(*grid.values()):
        kw = dict(zip(grid, vals, strict=True))
        t, marked = Tally(), []
        for _, img, c, d, fresh, _ in tiles:
            hm = detect_hazards(img, NAC_MPP, HazardParams(**kw))
            t.add(hm.occupancy, c, d, fresh & (d >= MIN_LABEL_PX))
            marked.append(hm.occupancy.mean())
        row = [f"{kw}: NAC {t.cells()} marked {np.mean(marked):.3f};"]
        for e, img in images.items():
            hm = detect_hazards(img, 1.0, HazardParams(sun_elevation_deg=float(e), **kw),
                                exclude=pit)
            s = evaluate_detection(hm.occupancy, centres, diam, recall_mask=diam >= 2)
            row.append(f"{e}: {s.recall:.2f}/{(hm.occupancy & ~pit).mean() / cover:.1f}x")
        print(" ".join(row), flush=True)


def summary(seeds: list[int], suns: list[float], extent_m: float) -> None:
    """``--summary``: the headline figures only, printed (see the module docstring)."""
    from sim.scene import SceneParams, generate_scene, render_orbital

    print("| seed | sun (deg) | recall >= 2 m | 2-3 m | >= 3 m | marked / truth |")
    print("|" + " --- |" * 6)
    for seed in seeds:
        scene = generate_scene(SceneParams(seed=seed, extent_m=extent_m))
        centres, diam, pit, cover = scene_truth(scene)
        d_m = diam * scene.frame.mpp
        big, small = d_m >= 2.0, (d_m >= 2.0) & (d_m < 3.0)
        for e in suns:
            image = render_orbital(scene, sun_elevation_deg=e, sun_azimuth_deg=SCENE_AZ)
            hm = detect_hazards(image, scene.frame.mpp, HazardParams(sun_elevation_deg=e),
                                exclude=pit)
            r = [evaluate_detection(hm.occupancy, centres, diam, recall_mask=sel).recall
                 for sel in (big, small, big & ~small)]
            ratio = float((hm.occupancy & ~pit).mean()) / cover
            print(f"| {seed} | {e:g} | {r[0]:.3f} | {r[1]:.3f} | {r[2]:.3f} | {ratio:.2f} |",
                  flush=True)
    fresh, marked = Tally(), []
    for _, img, centres, diam, is_fresh, _ in nac_tiles():
        hm = detect_hazards(img, NAC_MPP, HazardParams())
        fresh.add(hm.occupancy, centres, diam, is_fresh & (diam >= MIN_LABEL_PX))
        marked.append(hm.occupancy.mean())
    print(f"NAC, 12 tiles: marked {np.mean(marked):.3f}; fresh recall | chance | lift | n = "
          f"{fresh.cells()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "docs" / "detection.md"))
    ap.add_argument("--scene-seeds", default="0,1,2", help="first: the table; all: the estimate")
    ap.add_argument("--quick", action="store_true", help="one scene seed, no resolution table")
    ap.add_argument("--calibrate", action="store_true", help="print the tuning grid and stop")
    ap.add_argument("--plans", action="store_true",
                    help="only the plans section, replaced in --out")
    ap.add_argument("--summary", action="store_true",
                    help="print the headline figures only (scene crop at --suns, NAC tiles)")
    ap.add_argument("--suns", default="10,15,20,30,45", help="--summary: sun elevations, deg")
    ap.add_argument("--extent-m", type=float, default=1280.0, help="--summary: crop side, m")
    args = ap.parse_args()
    if args.summary:
        summary([int(s) for s in args.scene_seeds.split(",")],
                [float(e) for e in args.suns.split(",")], args.extent_m)
        return
    if args.calibrate:
        calibrate()
        return
    if args.plans:
        section: list[str] = []
        failed = plans_section(section)
        replace_section(Path(args.out), section)
        print(f"plans: {len(PLAN_CASES) - failed} of {len(PLAN_CASES)}; wrote {args.out}")
        return
    seeds = [int(s) for s in args.scene_seeds.split(",")][: 1 if args.quick else None]
    t_start = time.perf_counter()
    lines = ["# Hazard detection on real images and on the built-in scene", "",
             f"Made by `{COMMAND}` (`bench/bench_detection_real.py`; its docstring defines "
             "every column). Fresh = the labelled crater casts a shadow; chance = recall of "
             "the labels mirrored through the tile centre; lift = recall - chance, pooled. "
             "Tuned on the NAC tiles marked *yes* and the scene's seed 0; the others are held "
             "out. *shadow* is the tile's share of cells under 0.35 of the local plain: "
             "the cast shadows a detector that finds every shadowed crater must mark.", "",
             FIRST_TABLE, ""]
    tiles = nac_tiles()
    nac = real_section("NAC", tiles, NAC_MPP, lines)
    guess = guessed_suns(tiles, lines)
    lines += ["## Mars, Nanedi Vallis HRSC tile at 12.5 m/px", "",
              f"At 12.5 m/px the image resolves hazards of {RESOLVE_PX * MARS_MPP:g} m and "
              "more (`planner.orbital.hazards.resolution`): planning on it is refused unless "
              "told to go on. Labels of 8 px (100 m) and more are scored.", ""]
    img, c, d, fresh = mars_tile()
    mars = real_section("Mars", [("Nanedi", img, c, d, fresh, False)], MARS_MPP, lines)
    lines += ["## Built-in scene (2560 m at 1 m/px), sun azimuth 125 deg", ""]
    sc = scene_section(seeds, lines)
    if not args.quick:
        resolution_section(lines)
        plans_section(lines)
    lines += [f"Whole run: {time.perf_counter() - t_start:.0f} s.", ""]
    out = Path(args.out)
    atomic_write_text(out, "\n".join(with_notes_kept(out, lines)))
    print(f"NAC: fresh recall {nac['fresh']:.3f}, chance {nac['chance']:.3f}, lift "
          f"{nac['lift']:.3f}, marked {nac['marked']:.3f}, degraded recall "
          f"{nac['degraded']:.3f}; fresh recall estimated/20/45 deg "
          f"{guess[None]:.3f}/{guess[20.0]:.3f}/{guess[45.0]:.3f}")
    print(f"Mars: fresh recall {mars['fresh']:.3f}, chance {mars['chance']:.3f}, marked "
          f"{mars['marked']:.3f}")
    for (e, given), (r, ratio) in sorted(sc["head"].items()):
        print(f"scene sun {e} {'given' if given else 'estimated'}: recall {r:.3f}, marked "
              f"{ratio:.2f} x truth")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
