"""Shape from shading gives the same heights whatever the BLAS thread count: a Dask worker
runs with one thread and the main process with all cores, and the built-in scene's cache
keeps a refined DTM made by either (a threaded BLAS dot product sums in another order, the
conjugate-gradient stop test then ends on another iteration: plans differed by 1e-5 m)."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys

import numpy as np

CODE = """
import hashlib, numpy as np
from planner.orbital.photoclinometry import integrate_sun_slope
rng = np.random.default_rng(7)
slope = rng.normal(0.0, 0.2, (300, 300))
w = np.ones_like(slope); w[100:180, 60:250] = 0.0  # unknown steps: the CG solve runs
z = integrate_sun_slope(slope, 1.0, weight=w, longest_m=400.0, rtol=1e-6, max_iter=200)
print(hashlib.sha256(np.ascontiguousarray(z).tobytes()).hexdigest())
"""


def _digest(threads: str) -> str:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": threads, "OMP_NUM_THREADS": threads,
           "MKL_NUM_THREADS": threads}
    out = subprocess.run([sys.executable, "-c", CODE], env=env, capture_output=True,
                         text=True, check=True, timeout=300)
    return out.stdout.strip()


def test_heights_do_not_depend_on_the_blas_thread_count():
    one, many = _digest("1"), _digest(str(max(os.cpu_count() or 2, 2)))
    assert len(one) == 64 and one == many


def test_the_solve_is_the_same_in_process():
    from planner.orbital.photoclinometry import integrate_sun_slope

    rng = np.random.default_rng(7)
    slope = rng.normal(0.0, 0.2, (300, 300))
    w = np.ones_like(slope)
    w[100:180, 60:250] = 0.0
    z = integrate_sun_slope(slope, 1.0, weight=w, longest_m=400.0, rtol=1e-6, max_iter=200)
    assert hashlib.sha256(np.ascontiguousarray(z).tobytes()).hexdigest() == _digest("1")
