"""The blue-screen studio around the performer, with the imperfections of a real one.

Per camera, once: each pixel's ray meets the floor (z = 0), the cylindrical blue screen of
radius ``wall_radius_m`` around the volume centre, or the dark ceiling above it. The screen
and floor are lit unevenly (a few soft lamp highlights at seeded places, darkening away from
the centre, lens vignetting). Per frame: the performer's soft floor shadow, blue spill onto
the performer (rim and floor bounce), and Gaussian sensor noise; JPEG compression is applied
when the frame is encoded. Images are BGR, float32 0-255 until the final uint8.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig

from mvvbench.studio.raycast import Hits, ViewRays


@dataclass(frozen=True)
class Backdrop:
    """A camera's empty studio.

    Attributes:
        image: (H, W, 3) float32 BGR 0-255, the clean plate without noise or shadow.
        floor_xy: (H, W, 2) float32 world xy where the pixel sees the floor, NaN elsewhere.
        screen_bgr: (3,) float32 the screen's colour (the spill colour).
        noise_bank: (2H, 2W, 3) float32 sensor noise, grey levels, windows of which are added per frame.
    """

    image: np.ndarray
    floor_xy: np.ndarray
    screen_bgr: np.ndarray
    noise_bank: np.ndarray


def make_backdrop(rays: ViewRays, cfg: DictConfig, *, centre: np.ndarray, wall_radius_m: float, rng: np.random.Generator) -> Backdrop:
    """The clean plate for one camera; ``rng`` places the lamps (seed it the same for every camera)."""
    d = rays.directions
    o = rays.origin
    H, W = d.shape[:2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(d[..., 2] < 0, -o[2] / d[..., 2], np.inf)
        # ray against the vertical cylinder |xy - centre| = R, from inside
        oc = o[:2] - centre[:2]
        a = d[..., 0] ** 2 + d[..., 1] ** 2
        b = d[..., 0] * oc[0] + d[..., 1] * oc[1]
        c = oc @ oc - wall_radius_m**2
        t_wall = (-b + np.sqrt(np.maximum(b * b - a * c, 0))) / np.maximum(a, 1e-12)
    floor_hit = t_floor < t_wall
    t = np.where(floor_hit, t_floor, t_wall)
    points = o + d * t[..., None]
    wall_hit = ~floor_hit & (points[..., 2] < float(cfg.wall_height_m))

    screen = np.asarray(cfg.screen_bgr, dtype=np.float32)
    floor = np.asarray(cfg.floor_bgr, dtype=np.float32)
    ceiling = np.asarray(cfg.ceiling_bgr, dtype=np.float32)
    light = 1.0 - float(cfg.falloff) * np.clip(np.linalg.norm(points[..., :2] - centre[:2], axis=-1) / wall_radius_m, 0, 1)
    lamp_angles = rng.uniform(0, 2 * np.pi, int(cfg.lamps))
    lamp_heights = rng.uniform(0.5, float(cfg.wall_height_m) - 0.5, int(cfg.lamps))
    lamps = np.stack([centre[0] + wall_radius_m * np.cos(lamp_angles), centre[1] + wall_radius_m * np.sin(lamp_angles), lamp_heights], 1)
    for lamp in lamps:
        light = light + float(cfg.lamp_strength) * np.exp(-np.sum((points - lamp) ** 2, axis=-1) / (2 * 1.5**2))
    image = np.where(floor_hit[..., None], floor, np.where(wall_hit[..., None], screen, ceiling)) * light[..., None]
    # vignetting: cos^4-like falloff with the angle from the optical axis
    optical_axis = rays.camera.R[2]
    cos_angle = np.clip(d @ optical_axis, 0, 1)
    image = image * (1 - float(cfg.vignetting) * (1 - cos_angle**4))[..., None]
    floor_xy = np.where(floor_hit[..., None], points[..., :2], np.nan).astype(np.float32)
    bank = noise_bank(image.shape, float(cfg.noise_sigma), rng)
    return Backdrop(np.clip(image, 0, 255).astype(np.float32), floor_xy, screen, bank)


def composite(
    backdrop: Backdrop, rays: ViewRays, hits: Hits, shadow_points: np.ndarray, cfg: DictConfig, rng: np.random.Generator
) -> np.ndarray:
    """One view's final BGR uint8 image: backdrop with floor shadow, the shaded performer, noise.

    ``shadow_points``: (K, 3) world points (joints) whose soft shadows fall straight down.
    """
    image = backdrop.image.copy()
    _add_shadow(image, backdrop.floor_xy, rays, shadow_points, cfg)
    flat = image.reshape(-1, 3)
    if len(hits.pixels):
        n = hits.normal
        d = rays.directions.reshape(-1, 3)[hits.pixels]
        key = np.asarray(cfg.key_light, dtype=np.float64)
        key = key / np.linalg.norm(key)
        ambient = float(cfg.ambient)
        shade = ambient + (1 - ambient) * np.clip(n @ key, 0, 1)
        rim = (1 - np.abs(np.einsum("ij,ij->i", n, d))) ** 2
        bounce = np.clip(-n[:, 2], 0, 1)
        spill = float(cfg.spill) * (0.6 * rim + 0.4 * bounce)
        flat[hits.pixels] = hits.albedo * 255.0 * shade[:, None] + spill[:, None] * backdrop.screen_bgr
    image += _noise(backdrop.noise_bank, image.shape, rng)
    np.clip(image, 0, 255, out=image)
    return image.astype(np.uint8)


def noise_bank(shape: tuple[int, int, int], sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Gaussian sensor noise (grey levels) for a (H, W, 3) image, twice as large each way, float32."""
    H, W, C = shape
    return rng.standard_normal((2 * H, 2 * W, C), dtype=np.float32) * np.float32(sigma)


def _noise(bank: np.ndarray, shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
    """A frame's noise: a window of the bank at a random offset (drawing fresh normals costs more)."""
    H, W = shape[:2]
    r, c = rng.integers(0, bank.shape[0] - H + 1), rng.integers(0, bank.shape[1] - W + 1)
    return bank[r : r + H, c : c + W]


def _add_shadow(image: np.ndarray, floor_xy: np.ndarray, rays: ViewRays, points: np.ndarray, cfg: DictConfig) -> None:
    """Darken floor pixels under ``points`` (K, 3): Gaussians in xy, fainter the higher the point."""
    strength, sigma = float(cfg.shadow_strength), float(cfg.shadow_sigma_m)
    if strength <= 0 or len(points) == 0:
        return
    reach = 3 * sigma
    lo, hi = points[:, :2].min(0) - reach, points[:, :2].max(0) + reach
    corners = np.array([[lo[0], lo[1], 0.0], [lo[0], hi[1], 0.0], [hi[0], lo[1], 0.0], [hi[0], hi[1], 0.0]])
    pix = rays.camera.project(corners)
    H, W = floor_xy.shape[:2]
    if np.any(np.isnan(pix)):
        r0, r1, c0, c1 = 0, H, 0, W
    else:
        r0, c0 = np.maximum(np.floor(pix.min(0)[::-1]).astype(int) - 2, 0)
        r1, c1 = np.minimum(np.ceil(pix.max(0)[::-1]).astype(int) + 3, (H, W))
    if r0 >= r1 or c0 >= c1:
        return
    window = floor_xy[r0:r1, c0:c1]
    with np.errstate(invalid="ignore"):
        near = (window[..., 0] > lo[0]) & (window[..., 0] < hi[0]) & (window[..., 1] > lo[1]) & (window[..., 1] < hi[1])
    if not np.any(near):
        return
    xy = window[near]
    weights = np.exp(-np.clip(points[:, 2], 0, None) / 1.0).astype(np.float32)
    d2 = np.sum((xy[:, None, :] - points[None, :, :2].astype(np.float32)) ** 2, axis=-1)
    cover = np.clip(np.exp(d2 * np.float32(-0.5 / sigma**2)) @ weights / 2.0, 0, 1)
    block = image[r0:r1, c0:c1]
    block[near] *= (1 - strength * cover)[:, None]
