"""A Table 2 method as one estimator object, and its folder on disk.

An :class:`Estimator` holds what a Table 2 cell fitted: the representation config (the front
end: mattes -> PVH -> spherical histogram, built per capture from its cameras exactly as the
``features`` stage builds it), the network (CNN1 for an ``embedding`` method, CNN2 for a
``regression`` one, VOX for a ``volumetric`` one), the fitted embedding (or a ``floor``'s mean pose), the facing model
(``table2.yaw: histogram_shift``: longitude spectra and yaw of the training frames) and the
root placement (``table2.root``). What it computes is chosen by its ``kind``, the Table 2 kind
its method's config declares (``mvvbench.base.methods``); its ``method`` is the row's name, for
display and provenance only. For a frame's histogram, centroid and bone offsets it gives what
the cell evaluated: joint positions (world metres) and local rotations (wxyz; none for a
regression). A ``volumetric`` estimator's front end gives the occupancy cube (``representation``
kind cube) where the others give a histogram, and its rotations are retargeted from its positions
with the mean training pose as the twist reference. An ``oracle`` needs the truth and is not an estimator.

On disk an estimator is a folder: ``estimator.json`` (kind, method and settings), ``arrays.npz``
(facing reference, mean pose, root offset, fallback skeleton), ``network.ckpt``
(``models.train.save_model``; VOX's ``models.vox_training.save_vox``), ``embedding.pkl`` and ``root_offset.pkl`` (pickles of the fitted
objects). ``mvvbench.estimate.mlflow_model`` wraps one as an ``mlflow.pyfunc`` model (docs/estimate.md).
"""

from __future__ import annotations

import json
import pickle
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mvvbench.base.methods import TABLE2_KINDS

# Format 2 records the method's kind in estimator.json; format 1 (behaviour read from the method's name) is refused.
FORMAT_VERSION = 2
ESTIMATOR_FILE = "estimator.json"
ARRAYS_FILE = "arrays.npz"
NETWORK_FILE = "network.ckpt"
EMBEDDING_FILE = "embedding.pkl"
ROOT_OFFSET_FILE = "root_offset.pkl"
# The Table 2 kinds an estimator can be (an oracle reads the ground truth).
ESTIMATOR_KINDS = tuple(kind for kind in TABLE2_KINDS if kind != "oracle")
ROOTS = ("centroid", "centroid_plus_train_offset", "centroid_plus_pose_offset")
# Stage names of the per-stage timings, in pipeline order.
# mattes: JPEG decode and chroma key of every view; volume: PVH, threshold and histogram (or cube);
# descriptor: the network (CNN1's descriptor, CNN2's or VOX's positions); placement: FK (VOX: retargeting).
STAGES = ("mattes", "volume", "descriptor", "embedding", "placement")
# Batches up to this size run the back end on one thread (torch, BLAS, OpenMP): splitting one
# small frame across threads costs more in synchronisation than it saves (on a busy 2-core machine
# at the quick profile's sizes, CNN1-small and the facing's alignment ran many times slower on two).
ONE_THREAD_FRAMES = 8
_THREADPOOLS: list[Any] = []  # one threadpoolctl controller, made on first use (it scans the loaded libraries)


class EstimatorFormatError(ValueError):
    """An estimator folder this mvvbench cannot read (another format version, or no kind)."""


class StageTimes:
    """Seconds spent per stage (``STAGES``), summed over calls; ``frames`` counts front-end frames."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {name: 0.0 for name in STAGES}
        self.frames = 0

    @contextmanager
    def timing(self, stage: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] += time.perf_counter() - start


@dataclass(frozen=True)
class Estimates:
    """Estimates of F frames.

    Attributes:
        positions: (F, 21, 3) float64 joint positions, world frame, metres.
        rotations: (F, 21, 4) float64 local rotations, unit wxyz, or None (a regression gives positions only).
        variance: (F,) float64 predictive variance (GP, GPLVM) or None.
    """

    positions: np.ndarray
    rotations: np.ndarray | None = None
    variance: np.ndarray | None = None


@dataclass
class FacingModel:
    """The root's yaw by longitude alignment with training frames (Table 2's ``facing`` stage).

    Attributes:
        spectra: (T, R, N // 2 + 1) complex128 ``longitude_spectra`` of the training histograms.
        yaw: (T,) radians, the training frames' root yaw.
        neighbours: aligned training frames averaged (already capped at T).
        latitude_bands: latitude bands summed before aligning, or None for every row.
        candidates: with ``yaw_reference: descriptor``, nearest training descriptors searched (capped at T).
        descriptors: (T, D) float32 training descriptors for that search, else None.
    """

    spectra: np.ndarray
    yaw: np.ndarray
    neighbours: int
    latitude_bands: int | None
    candidates: int | None = None
    descriptors: np.ndarray | None = None
    _index: Any = field(default=None, repr=False)
    _alignment: Any = field(default=None, repr=False)

    def estimate(self, histograms: np.ndarray, descriptors: np.ndarray | None) -> np.ndarray:
        """(F,) radians for (F, K, N, N) histograms (and (F, D) descriptors with ``candidates``)."""
        from mvvbench.embeddings.yaw import estimate_yaw, longitude_spectra

        query = longitude_spectra(histograms, latitude_bands=self.latitude_bands)
        candidates = None
        if self.candidates is not None:
            if descriptors is None or self.descriptors is None:
                raise ValueError("yaw_reference=descriptor needs the frames' and the training frames' descriptors")
            if self._index is None:
                from mvvbench.embeddings.nearest import DescriptorIndex

                self._index = DescriptorIndex(np.asarray(self.descriptors))
            _, candidates = self._index.query(np.asarray(descriptors), k=self.candidates)
        columns = np.shape(histograms)[-1]
        reference = self.spectra
        if candidates is None:  # every frame aligns with all training frames: lay them out once
            if getattr(self, "_alignment", None) is None:
                from mvvbench.embeddings.yaw import AlignmentReference

                self._alignment = AlignmentReference.of(self.spectra, columns=columns)
            reference = self._alignment
        return estimate_yaw(query, reference, self.yaw, columns=columns, neighbours=self.neighbours, candidates=candidates)

    def __getstate__(self) -> dict[str, Any]:
        # The alignment layout is rebuilt on first use: it would double the pickle.
        return {k: v for k, v in self.__dict__.items() if k != "_alignment"}


@dataclass
class Placement:
    """Where FK roots the estimated rotations (``table2.root``): the centroid, plus the training
    frames' mean hips offset (``mean_offset``, (3,) m) or a pose-regressed one (``pose_offset``)."""

    root: str
    mean_offset: np.ndarray | None = None
    pose_offset: Any = None

    def __post_init__(self) -> None:
        if self.root not in ROOTS:
            raise ValueError(f"root must be one of {ROOTS}, got {self.root!r}")

    def positions(self, rotations: np.ndarray, bone_offsets: np.ndarray, centroids: np.ndarray) -> np.ndarray:
        """(F, 21, 3) world metres for (F, 21, 4) wxyz rotations, (F, 21, 3) bone offsets and (F, 3) centroids."""
        from mvvbench.embeddings.positions import joint_positions_from_rotations

        offset = None
        if self.root == "centroid_plus_train_offset":
            offset = self.mean_offset
        elif self.root == "centroid_plus_pose_offset":
            offset = self.pose_offset.predict(rotations, bone_offsets)
        return joint_positions_from_rotations(rotations, bone_offsets, centroids, root_offset=offset)


@dataclass(kw_only=True)
class Estimator:
    """One Table 2 method, fitted; see the module docstring.

    Attributes:
        kind: what it computes, a Table 2 kind (``mvvbench.base.methods.TABLE2_KINDS``) but ``oracle``:
            ``embedding`` (CNN1 descriptor -> embedding -> rotations, facing, placement),
            ``regression`` (the network regresses joint positions), ``floor`` (the mean pose,
            facing, placement) or ``volumetric`` (VOX on the occupancy cube -> positions, rotations
            retargeted from them).
        method: the row's name (``GP``, ``REG+FT``, a plug-in's own): display and provenance only.
        representation: the ``representation`` config (nested as the YAML) of the front end.
        skeleton: (21, 3) metres, bone offsets used for a capture that carries none (training frames' mean).
        network: CNN1 (embedding), CNN2 (regression) or VOX (volumetric); None for a floor.
        descriptor_layer: CNN1's descriptor layer (``fc1``/``fc2``) for an embedding.
        embedding: the fitted embedding (``mvvbench.embeddings``) of an embedding method.
        mean_pose: (21, 4) wxyz for a floor; for a volumetric estimator, the retargeting's twist reference
            (the training frames' mean local rotations).
        facing: the facing model, or None (``table2.yaw: none``, and a regression).
        placement: the root placement (not a regression).
        info: provenance (table, row, params, run), kept in ``estimator.json``.
    """

    kind: str
    method: str
    representation: dict[str, Any]
    skeleton: np.ndarray
    network: Any = None
    descriptor_layer: str | None = None
    embedding: Any = None
    mean_pose: np.ndarray | None = None
    facing: FacingModel | None = None
    placement: Placement | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in TABLE2_KINDS:
            raise ValueError(f"estimator {self.method}: kind must be one of {ESTIMATOR_KINDS}, got {self.kind!r}")
        if self.kind not in ESTIMATOR_KINDS:
            raise ValueError(f"estimator {self.method}: kind {self.kind!r} is not an estimator (it reads the ground truth)")
        needs = {
            "network": self.kind in ("embedding", "regression", "volumetric"),
            "embedding": self.kind == "embedding",
            "mean_pose": self.kind in ("floor", "volumetric"),
            "placement": self.kind in ("embedding", "floor"),
        }
        missing = [name for name, needed in needs.items() if needed and getattr(self, name) is None]
        if missing:
            raise ValueError(f"estimator {self.method} (kind {self.kind}) needs {missing}")
        self.skeleton = np.asarray(self.skeleton, dtype=np.float64)
        if self.skeleton.shape != (21, 3):
            raise ValueError(f"expected skeleton bone offsets (21, 3), got {self.skeleton.shape}")

    @property
    def gives_rotations(self) -> bool:
        """Its estimates carry joint rotations (everything but a regression, which gives positions)."""
        return self.kind != "regression"

    # ---- the front end -------------------------------------------------------------------

    def front_end(self, capture: Any) -> Any:
        """The :class:`~mvvbench.volume.pipeline.FrontEnd` of an open capture, as the features stage builds it."""
        from mvvbench.volume.features import capture_front_end, representation_config

        return capture_front_end(capture, representation_config(self.representation))

    def frame_volume(self, front: Any, encoded: list[bytes], times: StageTimes | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One frame's encoded views -> ((K, N, N) float32 histogram, or the (1, S, S, S) cube of a
        volumetric estimator, and the (3,) float64 centroid, world metres)."""
        times = times or StageTimes()
        with times.timing("mattes"):
            mattes = front.mattes_from_encoded(encoded)
        with times.timing("volume"):
            volume = front.process_mattes(mattes)
        times.frames += 1
        return volume.histogram, np.asarray(volume.centroid, dtype=np.float64)

    # ---- the back end --------------------------------------------------------------------

    def estimate(
        self, histograms: np.ndarray, centroids: np.ndarray, bone_offsets: np.ndarray | None = None, times: StageTimes | None = None
    ) -> Estimates:
        """Estimates of F frames from their front-end output.

        Args:
            histograms: (F, K, N, N) float32 spherical histograms; (F, 1, S, S, S) occupancy cubes for a volumetric estimator.
            centroids: (F, 3) float64 volume centroids, world metres.
            bone_offsets: (F, 21, 3) or (21, 3) the performer's bone offsets, metres (default ``skeleton``).
            times: accumulates the seconds of each stage.
        """
        times = times or StageTimes()
        histograms = np.asarray(histograms, dtype=np.float32)
        centroids = np.asarray(centroids, dtype=np.float64)
        volume_ndim, volume_shape = (5, "(F, 1, S, S, S) cubes") if self.kind == "volumetric" else (4, "histograms (F, K, N, N)")
        if histograms.ndim != volume_ndim or centroids.shape != (len(histograms), 3):
            raise ValueError(f"expected {volume_shape} and centroids (F, 3), got {histograms.shape}, {centroids.shape}")
        frames = len(histograms)
        bones = self.skeleton if bone_offsets is None else np.asarray(bone_offsets, dtype=np.float64)
        bones = np.broadcast_to(bones, (frames, 21, 3))
        if self.kind == "regression":
            from mvvbench.models.inference import predict_positions

            with times.timing("descriptor"), _small_batch_threads(frames):
                positions = predict_positions(self.network, histograms, centroids=centroids, progress=False)
            return Estimates(positions.astype(np.float64))
        if self.kind == "volumetric":
            with _small_batch_threads(frames):
                return self._volumetric(histograms, centroids, bones, times)
        with _small_batch_threads(frames):
            return self._embedded(histograms, centroids, bones, times)

    def _volumetric(self, cubes: np.ndarray, centroids: np.ndarray, bones: np.ndarray, times: StageTimes) -> Estimates:
        """The back end of a volumetric estimator (VOX); see :meth:`estimate`."""
        from mvvbench.models.vox import positions_to_rotations
        from mvvbench.models.vox_training import predict_vox

        with times.timing("descriptor"):
            positions, rotations = predict_vox(self.network, cubes, centroids=centroids, progress=False)
        with times.timing("placement"):
            if rotations is None:
                rotations = positions_to_rotations(positions, bones, reference_wxyz=self.mean_pose)
        return Estimates(positions, rotations)

    def _embedded(self, histograms: np.ndarray, centroids: np.ndarray, bones: np.ndarray, times: StageTimes) -> Estimates:
        """The back end of the rotation kinds (embedding, floor); see :meth:`estimate`."""
        frames = len(histograms)
        descriptors = None
        if self.kind == "embedding":
            from mvvbench.models.descriptors import extract

            with times.timing("descriptor"):
                descriptors = extract(self.network, histograms, self.descriptor_layer, progress=False).astype(np.float32)
        from mvvbench.embeddings.base import predicts_std

        variance = None
        with times.timing("embedding"):
            if self.kind == "floor":
                rotations = np.repeat(self.mean_pose[None], frames, axis=0)
            elif predicts_std(self.embedding):
                rotations, std = self.embedding.predict(descriptors, return_std=True)
                variance = np.asarray(std, dtype=np.float64) ** 2
            else:
                rotations = self.embedding.predict(descriptors)
            if self.facing is not None:
                from mvvbench.embeddings.yaw import with_root_yaw

                rotations = with_root_yaw(rotations, self.facing.estimate(histograms, descriptors))
        with times.timing("placement"):
            positions = self.placement.positions(rotations, bones, centroids)
        return Estimates(positions, np.asarray(rotations, dtype=np.float64), variance)

    def estimate_capture(
        self, capture: Any, *, frames: np.ndarray | None = None, times: StageTimes | None = None, progress: bool = False
    ) -> Estimates:
        """Estimates of an open capture's frames (all, or ``frames`` indices), in one batch as Table 2 evaluates them."""
        from tqdm import tqdm

        times = times or StageTimes()
        frames = np.arange(capture.frame_count) if frames is None else np.asarray(frames, dtype=np.int64)
        front = self.front_end(capture)
        histograms = np.empty((len(frames), *front.histogram_shape()), np.float32)
        centroids = np.empty((len(frames), 3))
        for row, i in enumerate(tqdm(frames, desc="front end", unit="frame", disable=not progress, leave=False)):
            histograms[row], centroids[row] = self.frame_volume(front, capture.encoded_images(int(i)), times)
        return self.estimate(histograms, centroids, capture_bone_offsets(capture, frames, self.skeleton), times)

    # ---- on disk -------------------------------------------------------------------------

    def save(self, folder: str | Path) -> Path:
        """Write the folder layout of the module docstring; returns ``folder``."""
        from mvvbench.models.train import save_model
        from mvvbench.models.vox_training import save_vox

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {"skeleton": self.skeleton}
        settings: dict[str, Any] = {
            "format": FORMAT_VERSION,
            "kind": self.kind,
            "method": self.method,
            "representation": self.representation,
            "descriptor_layer": self.descriptor_layer,
            "info": self.info,
            "root": None if self.placement is None else self.placement.root,
        }
        if self.network is not None:
            save_network = save_vox if self.kind == "volumetric" else save_model
            save_network(self.network, folder / NETWORK_FILE)
        if self.embedding is not None:
            (folder / EMBEDDING_FILE).write_bytes(pickle.dumps(self.embedding))
        if self.mean_pose is not None:
            arrays["mean_pose"] = np.asarray(self.mean_pose, dtype=np.float64)
        if self.placement is not None and self.placement.mean_offset is not None:
            arrays["root_mean_offset"] = np.asarray(self.placement.mean_offset, dtype=np.float64)
        if self.placement is not None and self.placement.pose_offset is not None:
            (folder / ROOT_OFFSET_FILE).write_bytes(pickle.dumps(self.placement.pose_offset))
        if self.facing is not None:
            settings["facing"] = {
                "neighbours": self.facing.neighbours,
                "latitude_bands": self.facing.latitude_bands,
                "candidates": self.facing.candidates,
            }
            arrays["facing_spectra"], arrays["facing_yaw"] = self.facing.spectra, self.facing.yaw
            if self.facing.descriptors is not None:
                arrays["facing_descriptors"] = self.facing.descriptors
        np.savez(folder / ARRAYS_FILE, **arrays)
        (folder / ESTIMATOR_FILE).write_text(json.dumps(settings, indent=2, default=_json_default))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> Estimator:
        """An estimator from :meth:`save`'s folder."""
        from mvvbench.models.train import load_model
        from mvvbench.models.vox_training import load_vox

        folder = Path(folder)
        settings_path = folder / ESTIMATOR_FILE
        if not settings_path.is_file():
            raise FileNotFoundError(f"{folder}: not an estimator folder (no {ESTIMATOR_FILE})")
        settings = json.loads(settings_path.read_text())
        if "kind" not in settings:
            raise EstimatorFormatError(
                f"{folder}: an estimator without a kind (estimator format {settings.get('format')!r}, logged by an older"
                f" mvvbench); re-log it: rerun its Table 2 sweep with tracking.log_models=paper_split or all (the cells"
                f" reuse their cached stages and log estimator format {FORMAT_VERSION})"
            )
        if settings.get("format") != FORMAT_VERSION:
            raise EstimatorFormatError(
                f"{settings_path}: estimator format {settings.get('format')!r}, this mvvbench reads {FORMAT_VERSION}"
            )
        arrays = dict(np.load(folder / ARRAYS_FILE, allow_pickle=False))
        load_network = load_vox if settings["kind"] == "volumetric" else load_model
        network = load_network(folder / NETWORK_FILE) if (folder / NETWORK_FILE).is_file() else None
        embedding = _unpickle(folder / EMBEDDING_FILE)
        facing = None
        if "facing" in settings:
            f = settings["facing"]
            facing = FacingModel(
                arrays["facing_spectra"],
                arrays["facing_yaw"],
                int(f["neighbours"]),
                f["latitude_bands"],
                f["candidates"],
                arrays.get("facing_descriptors"),
            )
        placement = None
        if settings["root"] is not None:
            placement = Placement(settings["root"], arrays.get("root_mean_offset"), _unpickle(folder / ROOT_OFFSET_FILE))
        return cls(
            kind=settings["kind"],
            method=settings["method"],
            representation=settings["representation"],
            skeleton=arrays["skeleton"],
            network=network,
            descriptor_layer=settings["descriptor_layer"],
            embedding=embedding,
            mean_pose=arrays.get("mean_pose"),
            facing=facing,
            placement=placement,
            info=settings.get("info", {}),
        )


@contextmanager
def _small_batch_threads(frames: int) -> Iterator[None]:
    """One thread for torch and the BLAS/OpenMP pools over a batch of at most ``ONE_THREAD_FRAMES``
    frames (restored after); larger batches keep the libraries' settings."""
    if frames > ONE_THREAD_FRAMES:
        yield
        return
    import torch
    from threadpoolctl import ThreadpoolController

    if not _THREADPOOLS:
        _THREADPOOLS.append(ThreadpoolController())
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with _THREADPOOLS[0].limit(limits=1):
            yield
    finally:
        torch.set_num_threads(before)


def capture_bone_offsets(capture: Any, frames: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """(F, 21, 3) metres: the capture's ground-truth bone offsets of ``frames`` (what Table 2 places
    with), else its skeleton record's, else ``fallback`` (21, 3)."""
    if capture.has_poses:
        return np.asarray(capture.poses().bone_offsets, dtype=np.float64)[frames]
    offsets = capture.skeleton.offsets if capture.skeleton is not None else fallback
    return np.broadcast_to(np.asarray(offsets, dtype=np.float64), (len(frames), 21, 3)).copy()


def _unpickle(path: Path) -> Any:
    # Our own files, written by Estimator.save beside the weights they belong to.
    return pickle.loads(path.read_bytes()) if path.is_file() else None


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON-serialisable: {value!r}")
