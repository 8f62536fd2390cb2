"""Detections scored against truth hazard discs (recall and precision), and the tools to score
a labelled real image: crater boxes, which of them cast a shadow, the chance baseline."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from planner.core.errors import InputError


@dataclass(frozen=True)
class DetectionScore:
    """Detections matched to truth discs (see :func:`evaluate_detection`)."""

    recall: float
    precision: float
    n_truth: int  # truth hazards counted for recall
    n_truth_detected: int
    n_detected: int  # connected detected regions
    n_detected_true: int

    def __str__(self) -> str:
        return (f"recall {self.recall:.3f} ({self.n_truth_detected}/{self.n_truth}), "
                f"precision {self.precision:.3f} ({self.n_detected_true}/{self.n_detected})")


def evaluate_detection(occupancy: np.ndarray, truth_centres_px: np.ndarray,
                       truth_diameters_px: np.ndarray,
                       recall_mask: np.ndarray | None = None) -> DetectionScore:
    """Recall and precision of an occupancy grid against truth hazard discs.

    Matching rule: a truth hazard is *detected* when at least one occupied cell centre lies in
    its disc (centre ``(col, row)`` px, radius ``max(d / 2, 0.5)`` px, the half pixel so that a
    sub-pixel hazard can be hit by the cell that holds it). A detected region (8-connected
    component of ``occupancy``) is a *true positive* when any of its cells lies in any truth
    disc. ``recall_mask`` (bool per truth hazard) selects the hazards counted for recall, e.g.
    those of 2 m and more; all truth discs count for precision, so that finding a real but
    smaller feature is not called a false alarm.
    """
    occ = np.asarray(occupancy, dtype=bool)
    if occ.ndim != 2:
        raise InputError(f"occupancy must be 2-D, got shape {occ.shape}")
    centres = np.asarray(truth_centres_px, dtype=np.float64).reshape(-1, 2)
    diam = np.asarray(truth_diameters_px, dtype=np.float64).reshape(-1)
    if len(centres) != len(diam):
        raise InputError(f"truth centres ({len(centres)}) and diameters ({len(diam)}) differ "
                         "in number")
    sel = np.ones(len(diam), bool) if recall_mask is None else np.asarray(recall_mask, bool)
    radius = np.maximum(diam / 2.0, 0.5)
    rows, cols = occ.shape

    n_det, comp = cv2.connectedComponents(occ.astype(np.uint8), connectivity=8,
                                          ltype=cv2.CV_32S)
    n_det -= 1
    hit = np.zeros(len(diam), bool)
    true_comp = np.zeros(n_det + 1, bool)
    if n_det > 0 and len(diam):
        # Cells within each disc, all discs at once: a bounding square per disc, offsets
        # broadcast, cells outside the disc or the image discarded. Big discs are few, so
        # the offsets are built per distinct (ceil) radius.
        rad_i = np.ceil(radius).astype(np.int64)
        for r in np.unique(rad_i):
            idx = np.flatnonzero(rad_i == r)
            d = np.arange(-r, r + 1)
            dc, dr = np.meshgrid(d, d)
            cc = np.rint(centres[idx, 0])[:, None] + dc.ravel()[None, :]
            rr = np.rint(centres[idx, 1])[:, None] + dr.ravel()[None, :]
            inside = ((cc - centres[idx, 0:1]) ** 2 + (rr - centres[idx, 1:2]) ** 2
                      <= radius[idx, None] ** 2)
            inside &= (cc >= 0) & (cc < cols) & (rr >= 0) & (rr < rows)
            ci = np.where(inside, cc, 0).astype(np.int64)
            ri = np.where(inside, rr, 0).astype(np.int64)
            lab = np.where(inside, comp[ri, ci], 0)
            hit[idx] = (lab > 0).any(axis=1)
            true_comp[np.unique(lab)] = True
    true_comp[0] = False
    n_truth = int(sel.sum())
    n_hit = int((hit & sel).sum())
    n_tp = int(true_comp.sum())
    return DetectionScore(recall=n_hit / n_truth if n_truth else float("nan"),
                          precision=n_tp / n_det if n_det else float("nan"),
                          n_truth=n_truth, n_truth_detected=n_hit, n_detected=n_det,
                          n_detected_true=n_tp)


# ---------------------------------------------------------------------------------------------
# labelled real images: crater boxes, the shadow test, the chance baseline

SHADOW_RATIO = 0.35  # a box's darkest cells at most this fraction of the plain around it
SHADOW_QUANTILE = 0.05


def read_box_labels(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Crater labels as boxes (the CraterDANet text format: a header, then one
    ``ID,X,Y,W,H,C_X,CY`` line per crater, pixels): centres ``(n, 2)`` (col, row), diameters
    ``(n,)`` (the mean of the box's sides) and boxes ``(n, 4)`` (x, y, w, h)."""
    p = Path(path)
    try:
        a = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise InputError(f"{p}: not a crater label file ({type(exc).__name__}); expected a "
                         f"header and ID,X,Y,W,H,C_X,CY lines") from None
    if a.shape[1] != 7 or not np.isfinite(a).all():
        raise InputError(f"{p}: expected 7 numbers a line (ID,X,Y,W,H,C_X,CY), got {a.shape[1]}")
    return a[:, 5:7].copy(), (a[:, 3] + a[:, 4]) / 2.0, a[:, 1:5].copy()


def shadowed_boxes(image: np.ndarray, boxes: np.ndarray, ratio: float = SHADOW_RATIO,
                   quantile: float = SHADOW_QUANTILE) -> np.ndarray:
    """Which labelled craters cast a shadow: the box's ``quantile`` grey level is at most
    ``ratio`` of the plain around it (the median of the ring out to a box's size beyond it).

    A cast shadow gets only fill light (light scattered from lit ground nearby, earthshine):
    a few tenths of the plain's level at most, with the camera's blur. A sunlit wall tilted
    by ``s`` away from a sun of elevation ``e`` keeps ``sin(e - s) / sin(e)`` of the plain's
    light (Lambert), above 0.35 for every wall less steep than about 0.7 ``e``; so a box this
    dark holds a wall at about the sun's elevation or steeper, in shadow. The 5th percentile
    needs a few shadowed cells, not one dark pixel."""
    img = np.asarray(image, dtype=np.float64)
    rows, cols = img.shape
    out = np.zeros(len(boxes), bool)
    for i, (x, y, w, h) in enumerate(np.asarray(boxes, float)):
        x0, y0 = int(max(x, 0)), int(max(y, 0))
        x1, y1 = int(min(x + w, cols)), int(min(y + h, rows))
        if x1 <= x0 or y1 <= y0:
            continue
        X0, Y0 = int(max(x - w, 0)), int(max(y - h, 0))
        X1, Y1 = int(min(x + 2 * w, cols)), int(min(y + 2 * h, rows))
        around = np.ones((Y1 - Y0, X1 - X0), bool)
        around[y0 - Y0:y1 - Y0, x0 - X0:x1 - X0] = False
        plain = float(np.median(img[Y0:Y1, X0:X1][around])) if around.any() else float(
            np.median(img))
        out[i] = np.quantile(img[y0:y1, x0:x1], quantile) < ratio * plain
    return out


def mirrored(centres_px: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Label centres mirrored through the image centre: the same labels at unrelated places,
    so that their recall is what the map's coverage alone scores (chance)."""
    rows, cols = shape
    return np.array([cols - 1.0, rows - 1.0]) - np.asarray(centres_px, float)
