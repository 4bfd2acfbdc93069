"""Synthetic performers: proportions, clothing and colours, and their bodies as solids.

A performer is a 21-joint skeleton (``Skeleton.standard(height, limb_scale)``, optionally made a
little asymmetric left to right, :func:`asymmetric_skeleton`) dressed in capsules (limbs, neck,
head) and ellipsoids (pelvis, abdomen, chest, skirt). Sizes are for a 1.75 m adult and scale
with height; ``girth`` widens the torso and limbs. Every joint lies on a capsule's axis or
inside an ellipsoid, so it projects inside the silhouette in every view. Colours are BGR in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig

from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.joints import JOINT_INDEX, JOINT_NAMES, MIRROR_INDEX, Skeleton
from mvvbench.studio.raycast import Primitives

_REFERENCE_HEIGHT_M = 1.75
BOTTOMS = ("shorts", "trousers", "dress")
SLEEVES = ("short", "long")


@dataclass(frozen=True)
class Performer:
    """One synthetic performer.

    Attributes:
        name: label, e.g. ``"p03"``.
        height_m, limb_scale, girth: proportions (``girth`` 1 = average build).
        skeleton: 21-joint bone offsets, metres.
        bottom: ``"shorts"``, ``"trousers"`` or ``"dress"``; sleeves: ``"short"`` or ``"long"``.
        skin, top_colour, bottom_colour, shoe_colour: (3,) BGR albedo in [0, 1].
    """

    name: str
    height_m: float
    limb_scale: float
    girth: float
    skeleton: Skeleton
    bottom: str
    sleeves: str
    skin: np.ndarray
    top_colour: np.ndarray
    bottom_colour: np.ndarray
    shoe_colour: np.ndarray


def _choose(rng: np.random.Generator, weights: DictConfig | dict, allowed: tuple[str, ...], what: str) -> str:
    names = list(weights)
    unknown = [n for n in names if n not in allowed]
    if unknown:
        raise ValueError(f"performers.{what}: unknown {unknown}, expected some of {allowed}")
    p = np.array([float(weights[n]) for n in names])
    if np.any(p < 0) or p.sum() <= 0:
        raise ValueError(f"performers.{what}: weights must be non-negative and not all zero, got {dict(weights)}")
    return names[rng.choice(len(names), p=p / p.sum())]


def _colour(rng: np.random.Generator, palette) -> np.ndarray:
    colours = np.asarray(palette, dtype=np.float64)
    if colours.ndim != 2 or colours.shape[1] != 3:
        raise ValueError(f"a colour palette is a list of [B, G, R] 0-255 triples, got shape {colours.shape}")
    jitter = rng.uniform(-12, 12, 3)
    return np.clip(colours[rng.integers(len(colours))] + jitter, 0, 255) / 255.0


def sample_performer(rng: np.random.Generator, cfg: DictConfig, name: str) -> Performer:
    """A random performer from the ``performers`` config (ranges, clothing weights, palettes)."""
    height = float(rng.uniform(*cfg.height_m))
    limb_scale = float(rng.uniform(*cfg.limb_scale))
    girth = float(rng.uniform(*cfg.girth))
    bottom = _choose(rng, cfg.bottom, BOTTOMS, "bottom")
    sleeves = _choose(rng, cfg.sleeves, SLEEVES, "sleeves")
    return Performer(
        name=name,
        height_m=height,
        limb_scale=limb_scale,
        girth=girth,
        skeleton=Skeleton.standard(height, limb_scale=limb_scale),
        bottom=bottom,
        sleeves=sleeves,
        skin=_colour(rng, cfg.skin_bgr),
        top_colour=_colour(rng, cfg.garment_bgr),
        bottom_colour=_colour(rng, cfg.garment_bgr),
        shoe_colour=_colour(rng, cfg.shoe_bgr),
    )


def asymmetric_skeleton(skeleton: Skeleton, rng: np.random.Generator, sd: float) -> Skeleton:
    """``skeleton`` with each left/right pair of bones (every ``left_`` joint's offset and its
    ``right_`` twin's) of unlike lengths: left times exp(d / 2), right times exp(-d / 2), with
    d ~ N(0, ``sd``) per pair, so the relative difference is about d. Directions are kept."""
    if sd < 0:
        raise ValueError(f"bone asymmetry must be >= 0, got {sd}")
    offsets = skeleton.offsets.copy()
    for j, name in enumerate(JOINT_NAMES):
        if name.startswith("left_"):
            d = rng.normal(0.0, sd)
            offsets[j] *= np.exp(d / 2)
            offsets[MIRROR_INDEX[j]] *= np.exp(-d / 2)
    return Skeleton(offsets, skeleton.names, skeleton.parents)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def body_primitives(performer: Performer, positions: np.ndarray, rotations: np.ndarray) -> Primitives:
    """The performer's solids in one pose.

    Args:
        performer: who.
        positions: (21, 3) global joint positions, world metres.
        rotations: (21, 4) global joint rotations, wxyz.
    """
    s = performer.height_m / _REFERENCE_HEIGHT_M
    g = performer.girth
    P = {name: positions[i] for name, i in JOINT_INDEX.items()}
    R = {name: quat.to_matrix(rotations[i]) for name, i in JOINT_INDEX.items()}
    offsets = performer.skeleton.offsets
    skin, top, bottom, shoe = performer.skin, performer.top_colour, performer.bottom_colour, performer.shoe_colour
    caps: list[tuple[np.ndarray, np.ndarray, float, np.ndarray]] = []
    ells: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def capsule(a: np.ndarray, b: np.ndarray, radius: float, colour: np.ndarray) -> None:
        caps.append((a, b, radius, colour))

    def along(a: np.ndarray, b: np.ndarray, fraction: float) -> np.ndarray:
        return a + fraction * (b - a)

    up_head = R["head"][:, 2]
    capsule(P["neck"], P["head"], 0.055 * s * np.sqrt(g), skin)
    capsule(P["head"] + 0.05 * s * up_head, P["head"] + 0.12 * s * up_head, 0.09 * s, skin)
    sleeve_end = 0.5 if performer.sleeves == "short" else 1.0
    for side in ("left", "right"):
        shoulder, upper, fore, hand = (P[f"{side}_{j}"] for j in ("shoulder", "upper_arm", "forearm", "hand"))
        capsule(P["chest"], shoulder, 0.05 * s * g, top)
        capsule(shoulder, upper, 0.05 * s * g, top)
        elbow_split = along(upper, fore, sleeve_end)
        capsule(upper, elbow_split, 0.046 * s * g, top)
        if sleeve_end < 1.0:
            capsule(elbow_split, fore, 0.042 * s * g, skin)
        capsule(fore, hand, 0.037 * s * g, top if performer.sleeves == "long" else skin)
        hand_direction = R[f"{side}_hand"] @ _unit(offsets[JOINT_INDEX[f"{side}_hand"]])
        capsule(hand, hand + 0.09 * s * hand_direction, 0.03 * s, skin)

        hip, knee, ankle, toe = (P[f"{side}_{j}"] for j in ("upper_leg", "leg", "foot", "toe"))
        thigh_colour = skin if performer.bottom == "dress" else bottom
        if performer.bottom == "shorts":
            shorts_end = along(hip, knee, 0.55)
            capsule(hip, shorts_end, 0.082 * s * g, bottom)
            capsule(shorts_end, knee, 0.068 * s * g, skin)
        else:
            capsule(hip, knee, (0.08 if performer.bottom == "trousers" else 0.072) * s * g, thigh_colour)
        shin_colour = bottom if performer.bottom == "trousers" else skin
        capsule(knee, ankle, (0.056 if performer.bottom == "trousers" else 0.05) * s * g, shin_colour)
        capsule(ankle, toe, 0.042 * s, shoe)
        toe_direction = R[f"{side}_toe"] @ _unit(offsets[JOINT_INDEX[f"{side}_toe"]])
        capsule(toe, toe + 0.05 * s * toe_direction, 0.032 * s, shoe)

    girth_radii = np.array([g, g, 1.0])
    pelvis_colour = bottom
    ells.append(
        (P["hips"] + R["hips"] @ np.array([0, 0, 0.03 * s]), R["hips"], np.array([0.165, 0.11, 0.12]) * s * girth_radii, pelvis_colour)
    )
    ells.append(((P["spine"] + P["chest"]) / 2, R["spine"], np.array([0.145, 0.1, 0.13]) * s * girth_radii, top))
    ells.append((P["chest"] + R["chest"] @ np.array([0, 0, 0.1 * s]), R["chest"], np.array([0.17, 0.11, 0.15]) * s * girth_radii, top))
    if performer.bottom == "dress":
        # a skirt hangs from the waist along the world vertical, turned with the hips' yaw
        forward = R["hips"][:, 1] * np.array([1.0, 1.0, 0.0])
        forward = _unit(forward) if np.linalg.norm(forward) > 1e-6 else np.array([0.0, 1.0, 0.0])
        z = np.array([0.0, 0.0, 1.0])
        skirt_axes = np.stack([np.cross(forward, z), forward, z], axis=1)
        centre = P["hips"] + np.array([0.0, 0.0, -0.1 * s])
        ells.append((centre, skirt_axes, np.array([0.21 * g, 0.19 * g, 0.27]) * s, bottom))

    return Primitives(
        capsule_a=np.array([c[0] for c in caps]),
        capsule_b=np.array([c[1] for c in caps]),
        capsule_radius=np.array([c[2] for c in caps]),
        capsule_colour=np.array([c[3] for c in caps]),
        ellipsoid_centre=np.array([e[0] for e in ells]),
        ellipsoid_axes=np.array([e[1] for e in ells]),
        ellipsoid_radii=np.array([e[2] for e in ells]),
        ellipsoid_colour=np.array([e[3] for e in ells]),
    )
