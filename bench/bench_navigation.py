"""The onboard navigation over a held-out campaign: plan-and-simulate runs on built-in scenes
the tests do not use (scene seeds 11-24 by default), rock abundance k up to 0.08 and 6 hidden
rocks per run. Prints the pass rate with its Wilson 95 % interval, the failures by cause (and
which of them come from the plan rather than the rover: a landing site or route on ground
steeper than the rover's rated slope, a tip-over, no plan), the rocks touched by what the
cameras had of them (the target: none that was in the field of view in a scan before
contact), detours, recoveries and times.

The campaign runs in ``--out`` (resumable: run the same command again and finished tasks are
skipped); ``--analyse-only`` reads an existing campaign folder.

    .venv/bin/python bench/bench_navigation.py --out logs/nav-campaign [--workers 1]
        [--scene-seeds 11,...,24] [--rock-k 0.02,0.05,0.08] [--hidden-rocks 6]
    .venv/bin/python bench/bench_navigation.py --analyse-only logs/nav-campaign
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.studies.campaign import (
    CampaignGrid,
    EngineOptions,
    expand_grid,
    run_campaign,
    wilson_interval,
)

RATED_SLOPE_DEG = 20.0  # the local map's limit (LocalMapConfig.max_slope_deg)
PLAN_CAUSES = ("no_plan", "tipped_over")


def _ints(text: str) -> tuple[int, ...]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return tuple(out)


def from_plan(row: dict[str, Any]) -> str:
    """Why a failed run is the plan's rather than the rover's ('' when it is the rover's)."""
    if row["cause"] in PLAN_CAUSES:
        return row["cause"]
    tilt0 = row.get("report.navigation.start_tilt_deg")
    if tilt0 is not None and tilt0 > RATED_SLOPE_DEG:
        return f"landing site steeper than the rated {RATED_SLOPE_DEG:g} deg ({tilt0:.1f} deg)"
    reasons = json.loads(row.get("report.navigation.reasons") or "[]")
    if row["cause"] == "stuck" and reasons and all("too_steep" in r for r in reasons):
        return "stuck on ground steeper than the rated slope (the route crosses it)"
    return ""


def _pct(k: int, n: int) -> str:
    ci = wilson_interval(k, n)
    if ci is None:
        return "n/a"
    return f"{100 * k / n:.1f} % ({k}/{n}; 95 % CI {100 * ci[0]:.1f} - {100 * ci[1]:.1f} %)"


def _rows(out: Path) -> list[dict[str, Any]]:
    """The campaign's rows: its table, or the part files of one still running."""
    if (out / "results.parquet").exists():
        return pq.read_table(out / "results.parquet").to_pylist()
    rows: dict[str, dict[str, Any]] = {}
    for f in sorted((out / "parts").glob("*.parquet")):
        for r in pq.read_table(f).to_pylist():
            rows[r["key"]] = r
    return list(rows.values())


def analyse(out: Path) -> int:
    rows = _rows(out)
    if not rows:
        print(f"campaign {out}: no runs yet")
        return 1
    n = len(rows)
    passed = [r for r in rows if r["cause"] == "pass"]
    print(f"campaign {out}: {n} runs")
    print(f"pass rate {_pct(len(passed), n)}")
    by_k: dict[float, list[dict[str, Any]]] = {}
    for r in rows:
        by_k.setdefault(r["rock_k"], []).append(r)
    for k, rs in sorted(by_k.items()):
        print(f"  rock k {k:g}: {_pct(sum(r['cause'] == 'pass' for r in rs), len(rs))}")
    fails = [r for r in rows if r["cause"] != "pass"]
    print(f"failures by cause: {dict(Counter(r['cause'] for r in fails))}")
    plan = [(r, from_plan(r)) for r in fails]
    plan_fails = [(r, why) for r, why in plan if why]
    nav_fails = [r for r, why in plan if not why]
    print(f"  from the plan (terrain and hazard engineers): {len(plan_fails)}")
    for r, why in plan_fails:
        print(f"    seed {r['scene_seed']} k {r['rock_k']:g}: {r['cause']}: {why}")
    print(f"  from the rover: {len(nav_fails)}")
    for r in nav_fails:
        print(f"    seed {r['scene_seed']} k {r['rock_k']:g}: {r['cause']}: "
              f"{(r.get('report.reason') or r.get('error_message') or '')[:160]}")
    drove = [r for r in rows if r.get("report.verdict")]
    excl = n - len(plan_fails)
    print(f"pass rate without the plan's failures: {_pct(len(passed), excl)}")
    vis: Counter[str] = Counter()
    for r in drove:
        for c in json.loads(r.get("report.collisions") or "[]"):
            vis[c.get("visibility") or "?"] += 1
    in_view = sum(int(r.get("report.contacts.in_view_before_contact") or 0) for r in drove)
    print(f"rocks touched: {sum(vis.values())} by visibility {dict(vis)}; in the field of "
          f"view in a scan before contact: {in_view}")
    met = Counter()
    for r in drove:
        for k in ("under_threshold", "occluded", "blind_zone", "outside_fov"):
            met[k] += int(r.get(f"report.contacts.hidden_met_never_seen.{k}") or 0)
    print(f"hidden on-route rocks met but never seen as obstacles: {dict(met)}")
    ratio = np.array([r["report.odometer_m"] / r["report.planned_length_m"] for r in passed])
    if len(ratio):
        print(f"driven / planned (passes): median {np.median(ratio):.3f}, p90 "
              f"{np.quantile(ratio, 0.9):.3f}, max {ratio.max():.3f}")
    rec = [int(r.get("report.navigation.attempts") or 0) for r in drove]
    print(f"recoveries: {sum(rec)} in {sum(x > 0 for x in rec)} runs; passes after a "
          f"recovery: {sum(int(r.get('report.navigation.attempts') or 0) > 0 for r in passed)}")
    tilt = np.array([r["report.max_tilt_deg"] for r in passed])
    if len(tilt):
        print(f"max tilt of passing runs: median {np.median(tilt):.1f} deg, max "
              f"{tilt.max():.1f} deg; above {RATED_SLOPE_DEG:g} deg: {(tilt > 20).sum()}")
    sim_s = [r.get("time.sim_s") for r in rows if r.get("time.sim_s")]
    if sim_s:
        print(f"drive wall time per run: median {np.median(sim_s):.0f} s, max "
              f"{max(sim_s):.0f} s")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("logs/nav-campaign"))
    ap.add_argument("--analyse-only", type=Path, default=None)
    ap.add_argument("--scene-seeds", default="11-24")
    ap.add_argument("--rock-k", default="0.02,0.05,0.08")
    ap.add_argument("--hidden-rocks", type=int, default=6)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--timeout-s", type=float, default=1800.0)
    args = ap.parse_args()
    if args.analyse_only is not None:
        return analyse(args.analyse_only)
    grid = CampaignGrid(scene_seeds=_ints(args.scene_seeds),
                        rock_k=tuple(float(v) for v in args.rock_k.split(",")),
                        hidden_rocks=(args.hidden_rocks,))
    tasks = expand_grid(grid)
    opts = EngineOptions(engine="dask" if args.workers > 0 else "serial",
                         workers=max(args.workers, 1), timeout_s=args.timeout_s,
                         replay_sample=0.0, progress=False)
    run = run_campaign(tasks, args.out, opts, log=print)
    print(f"ran {run.ran}, skipped {run.skipped}, complete {run.complete}")
    return analyse(args.out)


if __name__ == "__main__":
    sys.exit(main())
