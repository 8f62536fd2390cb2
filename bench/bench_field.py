"""Benchmark: multi-source distance field on the full 2560 x 2560 grid from ~2000 rim cells.

Same seeded grid as ``bench_astar.py`` (1 m cells, ~8% obstacles). Sources: the free cells of
a rim band 60-65 m from the grid centre (about 2000 cells, like the pit-rim goals). Prints our
field time (median of runs, after warm-up) and, as the baseline in this process, scikit-image's
``MCP_Geometric.find_costs`` from the same sources (the same move model, though it may cut
corners), as a ratio.

Run: python bench/bench_field.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_astar import MPP, make_grid

from planner.search.field import distance_field

RIM_INNER_M = 60.0
RIM_OUTER_M = 65.0


def rim_sources(cost: np.ndarray) -> np.ndarray:
    """(k, 2) free cells whose centre is RIM_INNER_M..RIM_OUTER_M from the grid centre."""
    rows, cols = cost.shape
    rr, cc = np.ogrid[:rows, :cols]
    d_m = np.hypot(rr - (rows - 1) / 2, cc - (cols - 1) / 2) * MPP
    return np.argwhere((d_m >= RIM_INNER_M) & (d_m < RIM_OUTER_M) & np.isfinite(cost))


def main() -> None:
    cost = make_grid()
    src = rim_sources(cost)
    print(f"grid {cost.shape[0]} x {cost.shape[1]} at {MPP} m/px, obstacles "
          f"{np.isinf(cost).mean():.1%}; {len(src)} free rim source cells")
    warm = distance_field(cost[:64, :64], MPP, np.array([[1, 1]]))  # numba cache / compile
    warm.path_from((5, 5))
    setup = []
    for _ in range(3):  # no valid source: validation, padding and allocation only
        t = time.perf_counter()
        distance_field(cost, MPP, np.array([[-1, -1]]))
        setup.append(time.perf_counter() - t)
    times = []
    for _ in range(5):
        t = time.perf_counter()
        f = distance_field(cost, MPP, src)
        times.append(time.perf_counter() - t)
    ours = float(np.median(times))
    reach = np.isfinite(f.dist_m)
    print(f"distance_field: median {ours * 1e3:.0f} ms, min {min(times) * 1e3:.0f} ms over "
          f"{len(times)} runs; {reach.mean():.1%} of cells reached, max distance "
          f"{f.dist_m[reach].max():.0f} m; of which setup (validate, pad, allocate) "
          f"{np.median(setup) * 1e3:.0f} ms")

    t = time.perf_counter()
    cells = np.argwhere(reach)[:: max(1, int(reach.sum()) // 1000)]
    n_steps = sum(len(f.path_from(c)) for c in cells)
    dt = time.perf_counter() - t
    print(f"Field.path_from: {len(cells)} paths ({n_steps / len(cells):.0f} cells mean) in "
          f"{dt * 1e3:.0f} ms = {dt / len(cells) * 1e6:.0f} us each")

    try:
        from skimage.graph import MCP_Geometric
    except ImportError:
        print("scikit-image not installed: no baseline")
        return
    t = time.perf_counter()
    costs, _ = MCP_Geometric(cost).find_costs([tuple(p) for p in src])
    base = time.perf_counter() - t
    both = reach & np.isfinite(costs)
    rel = (f.dist_m[both] - costs[both] * MPP) / np.maximum(costs[both] * MPP, 1e-12)
    print(f"skimage MCP_Geometric.find_costs (same sources): {base * 1e3:.0f} ms = "
          f"{base / ours:.1f} x ours; our distances vs its: median {np.median(rel):+.2e}, "
          f"max {rel.max():+.2e} relative (ours >= its where it cuts corners)")


if __name__ == "__main__":
    main()
