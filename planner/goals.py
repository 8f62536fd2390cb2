"""Goal assignment: each start gets its Euclidean-nearest rim goal (the paper's KNN, k = 1)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def nearest_goals(starts_rc: np.ndarray, goals_rc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index into ``goals_rc`` of the nearest goal for every start, and the distance in cells.

    The paper notes this is an approximation: the shortest *path* may end at a neighbouring rim
    cell. The ``field`` optimiser removes that approximation.
    """
    tree = cKDTree(np.asarray(goals_rc, dtype=np.float64))
    dist, idx = tree.query(np.asarray(starts_rc, dtype=np.float64), k=1)
    return idx.astype(np.int64), dist
