"""The orbital DTM product of a scene: what a rover team would have from LROC NAC stereo, made
from the truth surface so the planner can plan on terrain without ever seeing the truth.

Made like a NAC stereo DTM (``orbital_dtm``):

- posts every ``post_m`` = 2 m: NAC DTMs are typically sampled at 2 m (Burns et al. 2012,
  ISPRS Archives XXXIX-B4, 483), at least three times the 0.5 m image pixel to reduce matching
  noise (Tran et al. 2010, ISPRS Archives XXXVIII-4); the truth surface (rocks included:
  stereo sees boulders) is area-averaged onto them;
- smoothed to an effective resolution of ``effective_posts`` = 3 posts (6 m): a stereo matcher
  correlates a window of pixels, so relief narrower than a few posts is smeared (Kirk et al.
  2008, JGR 113, E00A24, for HiRISE; Henriksen et al. 2017, Icarus 283, 122, for NAC);
  a Gaussian whose full width at half maximum is that resolution;
- vertical noise of ``vertical_sigma_m`` = 0.25 m (1 sigma), correlated over the same window
  (white noise through the same Gaussian, rescaled): the expected precision of a stereo pair
  is ``EP = rho * GSD / (p/h)`` with a matching error ``rho`` ~ 0.2 pixel (Kirk et al. 2008;
  used for NAC by Henriksen et al. 2017); for 0.5 m pixels and a parallax-height ratio of 0.4
  (about 22 deg of convergence) that is 0.25 m.

Its noise is drawn from its own seed stream (``dtm_seed``), so making the product never changes
the scene. Not modelled: shadowed areas without correlation (the pit floor under a low sun is
interpolated in a real product), horizontal misregistration against the image, and the long-
wavelength tilt of the LOLA control (~1 m vertically, Henriksen et al. 2017).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import cv2
import numpy as np

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.orbital.dem import fit_to_grid

# Offset of the DTM's noise stream from the scene seed (the scene spawns its own streams from
# SeedSequence(seed); this is another sequence, so the scene is unchanged).
DTM_SEED_SALT = 0x0D7A
FWHM_PER_SIGMA = 2.0 * math.sqrt(2.0 * math.log(2.0))


@dataclass(frozen=True)
class DTMParams:
    """How the orbital DTM product is made (see the module doc for the figures' sources)."""

    post_m: float = 2.0
    effective_posts: float = 3.0
    vertical_sigma_m: float = 0.25

    def validate(self) -> None:
        if not (math.isfinite(self.post_m) and self.post_m > 0):
            raise InputError(f"dtm post_m must be > 0 m, got {self.post_m}")
        if not (math.isfinite(self.effective_posts) and self.effective_posts >= 1.0):
            raise InputError(f"dtm effective_posts must be >= 1, got {self.effective_posts}")
        if not (math.isfinite(self.vertical_sigma_m) and self.vertical_sigma_m >= 0):
            raise InputError(f"dtm vertical_sigma_m must be >= 0 m, got "
                             f"{self.vertical_sigma_m}")

    @property
    def effective_resolution_m(self) -> float:
        return self.post_m * self.effective_posts


@dataclass(frozen=True)
class OrbitalDTM:
    """An orbital DTM: ``elevation_m`` float32 on ``frame`` (posts ``frame.mpp`` apart, the
    scene's extent and centre), made with ``params`` and noise seed ``seed``."""

    elevation_m: np.ndarray
    frame: GridFrame
    params: DTMParams
    seed: int

    def on_grid(self, frame: GridFrame) -> np.ndarray:
        """The DTM resampled onto another grid of the same extent (the image's), float32."""
        out = fit_to_grid(self.elevation_m, self.frame.mpp, frame.shape, frame.mpp)
        if out is None:
            raise InputError(f"orbital DTM {self.frame.cols} x {self.frame.rows} at "
                             f"{self.frame.mpp:g} m does not cover the {frame.cols} x "
                             f"{frame.rows} grid at {frame.mpp:g} m")
        return out

    @property
    def description(self) -> str:
        p = self.params
        return (f"orbital DTM ({p.post_m:g} m posts, {p.effective_resolution_m:g} m effective "
                f"resolution, {p.vertical_sigma_m:g} m vertical noise, seed {self.seed})")

    def metadata(self) -> dict[str, Any]:
        return {"kind": "orbital-dtm", "description": self.description, "seed": self.seed,
                "shape_rows_cols": list(self.frame.shape), "post_m": self.frame.mpp,
                "params": asdict(self.params),
                "sources": ["Burns et al. 2012, ISPRS Archives XXXIX-B4, 483 (2 m posts)",
                            "Tran et al. 2010, ISPRS Archives XXXVIII-4 (posts >= 3x GSD)",
                            "Kirk et al. 2008, JGR 113, E00A24 (effective resolution, EP)",
                            "Henriksen et al. 2017, Icarus 283, 122 (NAC DTM precision)"]}


def _gaussian(z: np.ndarray, sigma_px: float) -> np.ndarray:
    if sigma_px <= 0:
        return z
    return cv2.GaussianBlur(z, (0, 0), sigmaX=sigma_px, borderType=cv2.BORDER_REFLECT)


def dtm_seed(scene_seed: int) -> int:
    """The noise seed of a scene's DTM product."""
    return int(np.random.SeedSequence([int(scene_seed), DTM_SEED_SALT]).generate_state(1)[0])


def orbital_dtm(scene: Any, params: DTMParams | None = None,
                seed: int | None = None) -> OrbitalDTM:
    """The orbital DTM product of ``scene`` (a ``sim.scene.Scene``): see the module doc.
    ``seed`` draws the noise (default: ``dtm_seed(scene.params.seed)``)."""
    p = params or DTMParams()
    p.validate()
    f: GridFrame = scene.frame
    n_cols = max(2, round(f.cols * f.mpp / p.post_m))
    n_rows = max(2, round(f.rows * f.mpp / p.post_m))
    post = f.cols * f.mpp / n_cols  # the extent is kept exactly
    surface = np.asarray(scene.surface_m(), dtype=np.float32)
    interp = cv2.INTER_AREA if post >= f.mpp else cv2.INTER_LINEAR
    z = cv2.resize(surface, (n_cols, n_rows), interpolation=interp)
    sigma_posts = p.effective_posts / FWHM_PER_SIGMA
    z = _gaussian(z, sigma_posts)
    s = dtm_seed(scene.params.seed) if seed is None else int(seed)
    if p.vertical_sigma_m > 0:
        noise = np.random.default_rng(s).standard_normal(z.shape).astype(np.float32)
        noise = _gaussian(noise, sigma_posts)
        noise *= np.float32(p.vertical_sigma_m / max(float(noise.std()), 1e-12))
        z = z + noise
    frame = GridFrame((n_rows, n_cols), post, f.center_xy_m)
    return OrbitalDTM(np.ascontiguousarray(z, dtype=np.float32), frame, p, s)
