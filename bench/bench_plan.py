"""Time per planning stage on the default scene (seed 0, 2560 x 2560 at 1 m/px, sun 30 deg).

Prints each stage of ``plan_mission`` for the three optimisers, best of ``--repeat`` runs, and
the optimisers as a ratio to ``field`` measured in the same process.

Run: .venv/bin/python bench/bench_plan.py [--repeat 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.config import MissionConfig
from planner.mission import plan_mission
from sim.scene import SceneParams, generate_scene, render_orbital

SUN_ELEVATION_DEG = 30.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    t0 = time.perf_counter()
    scene = generate_scene(SceneParams(seed=0))
    image = render_orbital(scene, sun_elevation_deg=SUN_ELEVATION_DEG, sun_azimuth_deg=125.0)
    print(f"scene + rendering: {time.perf_counter() - t0:.2f} s")
    best: dict[str, dict[str, float]] = {}
    for opt in ("field", "sa", "exhaustive"):
        for _ in range(args.repeat if opt != "exhaustive" else 1):
            plan = plan_mission(image, scene.frame.mpp, MissionConfig(optimizer=opt), seed=0,
                                sun_elevation_deg=SUN_ELEVATION_DEG)
            t = dict(plan.timings_s)
            t["total"] = sum(t.values())
            b = best.setdefault(opt, t)
            for k, v in t.items():
                b[k] = min(b[k], v)
        print(f"{opt:>10}: " + "  ".join(f"{k} {v:.3f} s" for k, v in best[opt].items())
              + f"  -> {plan.length_m:.1f} m")
    f = best["field"]["optimize"]
    for opt in ("sa", "exhaustive"):
        print(f"optimize {opt} / field: {best[opt]['optimize'] / f:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
