"""The studio of one dataset: rig, per-camera rays and clean plates, the performers, rendering.

Everything is a function of the composed ``synth`` config (and its seed), so worker
processes rebuild the same studio from the config alone. Randomness is drawn from
``numpy`` generators seeded by ``(seed, purpose, ...)`` tuples: the same seed gives the same
bytes whatever the number of workers.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, replace

import cv2
import numpy as np
from omegaconf import DictConfig

from mvvbench.capture.camera import Camera
from mvvbench.skeleton.kinematics import forward_kinematics
from mvvbench.studio.backdrop import Backdrop, composite, make_backdrop
from mvvbench.studio.performer import Performer, asymmetric_skeleton, body_primitives, sample_performer
from mvvbench.studio.raycast import ViewRays, cast
from mvvbench.studio.rig import ring_rig


def rng_for(seed: int, purpose: str, *keys: int) -> np.random.Generator:
    """A generator for one purpose (``"noise"``, ``"performers"``...) and integer keys, stable across runs."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(purpose.encode()), *map(int, keys)]))


@dataclass
class Studio:
    """Cameras, their rays and clean plates, and the dataset's performers."""

    cfg: DictConfig
    cameras: list[Camera]
    rays: list[ViewRays]
    backdrops: list[Backdrop]
    performers: list[Performer]
    volume_min: np.ndarray
    volume_max: np.ndarray

    @classmethod
    def from_config(cls, cfg: DictConfig) -> Studio:
        dataset = cfg.dataset
        vmin = np.asarray(dataset.volume_min, dtype=np.float64)
        vmax = np.asarray(dataset.volume_max, dtype=np.float64)
        width, height = image_size(cfg)
        cameras = ring_rig(
            dataset.rig, width=width, height=height, volume_min=vmin, volume_max=vmax, rng=rng_for(cfg.seed, f"{dataset.name}/rig")
        )
        rays = [ViewRays.of(c) for c in cameras]
        centre = (vmin + vmax) / 2
        ring = float(np.max(np.asarray(dataset.rig.ring_radius_m, dtype=np.float64)))
        wall = ring + float(cfg.backdrop.wall_margin_m)
        backdrops = [
            make_backdrop(r, cfg.backdrop, centre=centre, wall_radius_m=wall, rng=rng_for(cfg.seed, f"{dataset.name}/lamps")) for r in rays
        ]
        performer_cfg = cfg.performers if dataset.get("performers") is None else _merged(cfg.performers, dataset.performers)
        count = performer_count(cfg)
        rng = rng_for(cfg.seed, f"{dataset.name}/performers")
        performers = [sample_performer(rng, performer_cfg, f"p{i:02d}") for i in range(count)]
        if natural_twins(dataset):
            # a generator of its own per performer: the proportions and clothes stay those of exact twins
            bones = float(dataset.bone_asymmetry)
            performers = [
                replace(p, skeleton=asymmetric_skeleton(p.skeleton, rng_for(cfg.seed, f"{dataset.name}/bones", i), bones))
                for i, p in enumerate(performers)
            ]
        return cls(cfg, cameras, rays, backdrops, performers, vmin, vmax)

    def render(
        self, performer: int, local_rotations: np.ndarray, root_position: np.ndarray, rng: np.random.Generator
    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """All views of one pose: BGR uint8 (H, W, 3) images and boolean (H, W) silhouettes."""
        who = self.performers[performer]
        positions, rotations = forward_kinematics(who.skeleton, local_rotations[None], root_position[None])
        body = body_primitives(who, positions[0], rotations[0])
        images, masks = [], []
        for rays, backdrop in zip(self.rays, self.backdrops, strict=True):
            hits = cast(rays, body)
            images.append(composite(backdrop, rays, hits, positions[0], self.cfg.backdrop, rng))
            masks.append(hits.mask)
        return images, masks

    def encode(self, images: list[np.ndarray]) -> list[bytes]:
        """JPEG bytes of each view at ``studio.jpeg_quality`` (the last studio imperfection)."""
        params = [cv2.IMWRITE_JPEG_QUALITY, int(self.cfg.studio.jpeg_quality)]
        out = []
        for image in images:
            ok, data = cv2.imencode(".jpg", image, params)
            if not ok:
                raise RuntimeError("OpenCV failed to encode a JPEG image")
            out.append(data.tobytes())
        return out


def image_size(cfg: DictConfig) -> tuple[int, int]:
    """(width, height) pixels of the dataset's views: ``studio.<dataset>.image_width``/``_height``
    where the profile sets them, else ``studio.image_width``/``_height``."""
    sizes = cfg.studio.get(cfg.dataset.name) or {}
    return (int(sizes.get("image_width", cfg.studio.image_width)), int(sizes.get("image_height", cfg.studio.image_height)))


def natural_twins(dataset: DictConfig) -> bool:
    """Whether the dataset's left/right twins are a real performer's (``twins: natural``: asymmetric
    bodies and sides) or exact mirror images (``exact``); datasets without pose twins have no ``twins``."""
    twins = dataset.get("twins")
    if twins not in (None, "natural", "exact"):
        raise ValueError(f"dataset.twins must be 'natural' or 'exact', got {twins!r}")
    return twins == "natural"


def performer_count(cfg: DictConfig) -> int:
    """How many performers the dataset's profile asks for (ROM: ``studio.rom.performers``; Ballet: 1)."""
    sizes = cfg.studio.get(cfg.dataset.name, {})
    return int(sizes.get("performers", 1))


def _merged(base: DictConfig, override: DictConfig) -> DictConfig:
    from omegaconf import OmegaConf

    return OmegaConf.merge(base, override)
