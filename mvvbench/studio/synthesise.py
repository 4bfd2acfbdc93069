"""Plan a dataset's frames, render them (in a process pool or on Ray when it pays) and write MCAP captures.

ROM: one file; performer by performer, repetition by repetition, the 20 pose classes in
order (as that performer holds them, ``dataset.twins``), each with per-repetition joint
variation, a facing within ``dataset.facing_spread_deg`` of the front and a random placement; labels
``pose_class``, ``pose_name``, ``performer`` (``p00``...) and ``sequence``
(``p00_rep0``...). Ballet: one file per sequence, one dancer, 21-joint ground truth, motion
from procedural keyframes or BVH recordings (``dataset.motion``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

import mvvbench
from mvvbench.base.executors import Executor, worker_pool
from mvvbench.capture.format import CaptureMetadata, FrameLabel, FramePose
from mvvbench.capture.writer import CaptureWriter
from mvvbench.skeleton.bvh_reader import load_bvh
from mvvbench.skeleton.kinematics import forward_kinematics_per_frame
from mvvbench.studio.poses import (
    ballet_motion,
    dominant_side_styles,
    grounded_roots,
    performer_pose_classes,
    rom_pose_classes,
    vary,
    with_yaw,
)
from mvvbench.studio.studio import Studio, natural_twins, rng_for

GENERATOR = "mvvbench.studio"
_FRAMES_PER_TASK = 4


@dataclass(frozen=True)
class SequencePlan:
    """The frames of one output file: performer index, (F, 21, 4) wxyz rotations, (F, 3) roots, labels."""

    name: str
    path: Path
    performer: np.ndarray
    local_rotations: np.ndarray
    root_positions: np.ndarray
    labels: list[FrameLabel]

    @property
    def frame_count(self) -> int:
        return len(self.performer)


def plan(cfg: DictConfig, studio: Studio, output: Path) -> list[SequencePlan]:
    """The sequences the config asks for, with every frame's pose and label."""
    role = cfg.dataset.role  # conf/dataset/<name>.yaml: what the tables read the dataset for
    if role == "classification":  # performers holding labelled poses, as the ROM session
        return [_plan_rom(cfg, studio, output)]
    if role == "estimation":  # continuous sequences, as the Ballet ones
        return _plan_ballet(cfg, studio, output)
    raise ValueError(f"dataset {cfg.dataset.name}: role must be 'classification' or 'estimation', got {role!r}")


def _plan_rom(cfg: DictConfig, studio: Studio, output: Path) -> SequencePlan:
    path = output if output.suffix == ".mcap" else output / "rom.mcap"
    dataset = cfg.dataset
    templates = rom_pose_classes(dataset)
    repetitions = int(cfg.studio.rom.repetitions)
    centre = (studio.volume_min + studio.volume_max) / 2
    jitter = float(dataset.placement_jitter_m)
    spread = float(dataset.facing_spread_deg)
    if not 0 <= spread <= 180:
        raise ValueError(f"dataset.facing_spread_deg must be within [0, 180], got {spread}")
    natural = natural_twins(dataset)
    styles = dominant_side_styles(templates, rng_for(cfg.seed, "rom/dominance"), float(dataset.dominance_deg)) if natural else {}
    performer_ids, rotations, roots, labels = [], [], [], []
    for p, performer in enumerate(studio.performers):
        classes = templates
        if natural:
            rng = rng_for(cfg.seed, "rom/twins", p)
            dominant = "right" if rng.random() < float(dataset.right_handed) else "left"
            classes = performer_pose_classes(templates, rng, habit_deg=float(dataset.twin_asymmetry_deg), dominant=dominant, styles=styles)
        for rep in range(repetitions):
            rng = rng_for(cfg.seed, "rom/variation", p, rep)
            for pose in classes:
                q = with_yaw(vary(pose.rotations, rng, float(dataset.variation_deg)), np.deg2rad(rng.uniform(-spread, spread)))
                xy = centre[:2] + rng.uniform(-jitter, jitter, 2)
                performer_ids.append(p)
                rotations.append(q)
                roots.append(grounded_roots(performer.skeleton, q[None], xy[None])[0])
                labels.append(FrameLabel(pose.index, pose.name, performer.name, f"{performer.name}_rep{rep}"))
    return SequencePlan("rom", path, np.array(performer_ids), np.array(rotations), np.array(roots), labels)


def _plan_ballet(cfg: DictConfig, studio: Studio, output: Path) -> list[SequencePlan]:
    if output.suffix == ".mcap":
        raise ValueError(f"output={output}: Ballet has several sequences, give a directory (one .mcap per sequence)")
    dancer = studio.performers[0]
    centre = (studio.volume_min + studio.volume_max) / 2
    frames = int(cfg.studio.ballet.frames_per_sequence)
    rate = float(cfg.dataset.frame_rate)
    motion = cfg.dataset.motion
    plans = []
    if motion.source == "procedural":
        for seq in cfg.dataset.sequences:
            q, roots = ballet_motion(seq, cfg.dataset.moves, cfg.dataset.base_pose, dancer.skeleton, frames, rate, centre)
            plans.append(_ballet_plan(str(seq.name), output, q, roots, dancer.name))
    elif motion.source == "bvh":
        if not motion.bvh_files:
            raise ValueError("dataset.motion.source=bvh needs dataset.motion.bvh_files (one sequence per file)")
        for file in motion.bvh_files:
            q, roots = _bvh_motion(Path(file), motion, dancer.skeleton, frames, rate, centre)
            plans.append(_ballet_plan(Path(file).stem, output, q, roots, dancer.name))
    else:
        raise ValueError(f"dataset.motion.source must be 'procedural' or 'bvh', got {motion.source!r}")
    return plans


def _ballet_plan(name: str, output: Path, q: np.ndarray, roots: np.ndarray, performer: str) -> SequencePlan:
    labels = [FrameLabel(-1, "", performer, name) for _ in range(len(q))]
    return SequencePlan(name, output / f"{name}.mcap", np.zeros(len(q), dtype=int), q, roots, labels)


def _bvh_motion(path: Path, motion: DictConfig, skeleton, frames: int, rate: float, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A recording's rotations on our dancer; its root path scaled to her and centred in the volume."""
    clip = load_bvh(path, joint_map=motion.joint_map).resampled(rate)
    start = int(round(float(motion.start_s) * rate))
    q = clip.local_rotations[start : start + frames]
    roots = clip.root_positions[start : start + frames]
    if len(q) == 0:
        raise ValueError(f"{path}: no frames after start_s={motion.start_s} at {rate} Hz")
    scale = skeleton.offsets[0, 2] / clip.skeleton.offsets[0, 2]
    roots = roots * scale
    roots[:, :2] += centre[:2] - roots[:, :2].mean(axis=0)
    return q, roots


# ----------------------------------------------------------------------------- rendering

_WORKER_STUDIO: Studio | None = None


def _init_worker(cfg_container: dict) -> None:
    global _WORKER_STUDIO
    import cv2

    cv2.setNumThreads(1)
    _WORKER_STUDIO = Studio.from_config(OmegaConf.create(cfg_container))


def render_encoded(
    studio: Studio, seed: int, sequence_index: int, frame_index: int, performer: int, rotations: np.ndarray, root: np.ndarray
) -> list[bytes]:
    """JPEG bytes of every view of one frame; its noise is seeded by (seed, sequence, frame)."""
    rng = rng_for(seed, "noise", sequence_index, frame_index)
    images, _ = studio.render(performer, rotations, root, rng)
    return studio.encode(images)


def _render_task(task: tuple) -> list[list[bytes]]:
    seed, sequence_index, first, performers, rotations, roots = task
    assert _WORKER_STUDIO is not None
    return [
        render_encoded(_WORKER_STUDIO, seed, sequence_index, first + k, int(performers[k]), rotations[k], roots[k])
        for k in range(len(performers))
    ]


def _tasks(seed: int, index: int, sequence: SequencePlan) -> Iterator[tuple]:
    for first in range(0, sequence.frame_count, _FRAMES_PER_TASK):
        sl = slice(first, first + _FRAMES_PER_TASK)
        yield seed, index, first, sequence.performer[sl], sequence.local_rotations[sl], sequence.root_positions[sl]


def worker_count(cfg: DictConfig, total_frames: int, executor: Executor) -> int:
    """Processes to render with: ``studio.workers`` (``auto``: the CPU count; on Ray, the pool stops at
    the cluster's), never more than frames justify."""
    justified = total_frames // (2 * _FRAMES_PER_TASK)
    if cfg.studio.workers == "auto":
        return justified if executor.kind == "ray" else min(os.cpu_count() or 1, justified)
    return max(0, min(int(cfg.studio.workers), justified))


# ----------------------------------------------------------------------------- writing


def synthesise(cfg: DictConfig, output: Path) -> list[Path]:
    """Write the dataset ``cfg.dataset`` at the profile's sizes under ``output``; returns the files.

    ``cfg`` is the composed ``synth`` config. ROM: ``output`` is a ``.mcap`` file or a directory
    (then ``rom.mcap`` in it); Ballet: a directory, one ``<sequence>.mcap`` per sequence.
    """
    output = Path(output)
    studio = Studio.from_config(cfg)
    sequences = plan(cfg, studio, output)
    for seq in sequences:
        seq.path.parent.mkdir(parents=True, exist_ok=True)
    total = sum(s.frame_count for s in sequences)
    executor = Executor.from_config(cfg)
    workers = worker_count(cfg, total, executor)
    progress = tqdm(total=total, desc=f"synth {cfg.dataset.name}", unit="frame", disable=not cfg.studio.progress)
    pool = None
    if workers > 0:
        pool = worker_pool(executor, workers, _init_worker, (OmegaConf.to_container(cfg, resolve=True),))
    try:
        for index, seq in enumerate(sequences):
            if pool is None:
                frames = (
                    render_encoded(studio, cfg.seed, index, i, int(seq.performer[i]), seq.local_rotations[i], seq.root_positions[i])
                    for i in range(seq.frame_count)
                )
            else:
                frames = (f for chunk in pool.imap(_render_task, _tasks(cfg.seed, index, seq)) for f in chunk)
            _write_sequence(cfg, studio, seq, frames, progress)
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
        progress.close()
    return [s.path for s in sequences]


def capture_metadata(cfg: DictConfig, studio: Studio, sequence: SequencePlan) -> CaptureMetadata:
    """The metadata record of one synthetic file (volume bounds for the voxel grid included)."""
    performers = [
        {
            "name": p.name,
            "height_m": round(p.height_m, 4),
            "limb_scale": round(p.limb_scale, 4),
            "girth": round(p.girth, 4),
            "bottom": p.bottom,
            "sleeves": p.sleeves,
        }
        for p in studio.performers
    ]
    extra = {"profile": str(cfg.profile_name), "performers": json.dumps(performers)}
    if cfg.dataset.role == "classification":
        extra["pose_classes"] = json.dumps([c.name for c in rom_pose_classes(cfg.dataset)])
        extra["twins"] = str(cfg.dataset.twins)
        extra["facing_spread_deg"] = f"{float(cfg.dataset.facing_spread_deg):g}"
    else:
        extra["motion_source"] = str(cfg.dataset.motion.source)
    return CaptureMetadata(
        dataset=str(cfg.dataset.name),
        generator=GENERATOR,
        generator_version=mvvbench.__version__,
        seed=int(cfg.seed),
        volume_min=studio.volume_min,
        volume_max=studio.volume_max,
        frame_rate=float(cfg.dataset.frame_rate),
        camera_count=len(studio.cameras),
        sequence=sequence.name,
        extra=extra,
    )


def _write_sequence(cfg: DictConfig, studio: Studio, seq: SequencePlan, frames: Iterator[list[bytes]], progress: tqdm) -> None:
    skeletons = [p.skeleton for p in studio.performers]
    performers = set(seq.performer.tolist())
    single = skeletons[performers.pop()] if len(performers) == 1 else None
    rate = float(cfg.dataset.frame_rate)
    offsets = np.stack([skeletons[p].offsets for p in seq.performer])
    all_positions = forward_kinematics_per_frame(offsets, seq.local_rotations, seq.root_positions)[0]
    with CaptureWriter(
        seq.path,
        metadata=capture_metadata(cfg, studio, seq),
        cameras=studio.cameras,
        skeleton=single,
        image_format="jpeg",
        jpeg_quality=int(cfg.studio.jpeg_quality),
    ) as writer:
        for i, images in enumerate(frames):
            q, root = seq.local_rotations[i], seq.root_positions[i]
            pose = FramePose(local_rotations=q, positions=all_positions[i], root_position=root, bone_offsets=offsets[i])
            writer.write_frame(int(round(i * 1e9 / rate)), images, pose=pose, label=seq.labels[i])
            progress.update(1)
