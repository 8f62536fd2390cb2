"""Peak memory of hazard detection on the default scene (seed 0, sun 30 deg at 125 deg, the
pit excluded): the process's resident size before the call and its peak during it (sampled
every 5 ms), with the numba functions compiled beforehand on a small crop.

    .venv/bin/python bench/bench_detection_memory.py
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.orbital.hazards import HazardParams, detect_hazards


def rss_mb() -> int:
    with open("/proc/self/status") as f:
        return int(f.read().split("VmRSS:")[1].split()[0]) // 1024


def main() -> None:
    from sim.scene import SceneParams, generate_scene, render_orbital

    scene = generate_scene(SceneParams(seed=0))
    pit = np.zeros(scene.frame.shape, np.uint8)
    cv2.fillPoly(pit, [np.round(scene.pit.outline_px).astype(np.int32)], 1)
    image = render_orbital(scene, sun_elevation_deg=30.0, sun_azimuth_deg=125.0)
    p = HazardParams(sun_elevation_deg=30.0)
    detect_hazards(image[:300, :300], scene.frame.mpp, p)  # compile, off the count
    del scene
    before = rss_mb()
    peak, done = [before], threading.Event()

    def watch() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], rss_mb())
            time.sleep(0.005)

    th = threading.Thread(target=watch)
    th.start()
    t0 = time.perf_counter()
    hm = detect_hazards(image, 1.0, p, exclude=pit.astype(bool))
    dt = time.perf_counter() - t0
    done.set()
    th.join()
    print(f"default scene {image.shape[1]} x {image.shape[0]} px: resident {before} MB before, "
          f"peak {peak[0]} MB during detection (+{peak[0] - before} MB), {dt:.1f} s, "
          f"{int(hm.occupancy.sum())} cells marked")


if __name__ == "__main__":
    main()
