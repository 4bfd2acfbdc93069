"""A Table 2 method as one estimator object, and its MLflow pyfunc wrapper.

An :class:`Estimator` holds what a Table 2 cell fitted: the representation config (the front
end: mattes -> PVH -> spherical histogram, built per capture from its cameras exactly as the
``features`` stage builds it), the network (CNN1 for NN/PLE/GP/GPLVM, CNN2 for REG), the fitted
embedding (or MEAN's mean pose), the facing model (``table2.yaw: histogram_shift``: longitude
spectra and yaw of the training frames) and the root placement (``table2.root``). For a
frame's histogram, centroid and bone offsets it gives what the cell evaluated: joint
positions (world metres) and local rotations (wxyz; none for REG). ORACLE needs the truth and
is not an estimator.

On disk an estimator is a folder: ``estimator.json`` (method and settings), ``arrays.npz``
(facing reference, mean pose, root offset, fallback skeleton), ``network.ckpt``
(``models.train.save_model``), ``embedding.pkl`` and ``root_offset.pkl`` (pickles of the fitted
objects). :class:`EstimatorModel` wraps one as an ``mlflow.pyfunc`` model (docs/estimate.md).
"""

from __future__ import annotations

import json
import os
import pickle
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mlflow.pyfunc
import numpy as np

FORMAT_VERSION = 1
ESTIMATOR_FILE = "estimator.json"
ARRAYS_FILE = "arrays.npz"
NETWORK_FILE = "network.ckpt"
EMBEDDING_FILE = "embedding.pkl"
ROOT_OFFSET_FILE = "root_offset.pkl"
METHODS = ("NN", "PLE", "GP", "GPLVM", "REG", "MEAN")
EMBEDDINGS = ("NN", "PLE", "GP", "GPLVM")
ROOTS = ("centroid", "centroid_plus_train_offset", "centroid_plus_pose_offset")
# Stage names of the per-stage timings, in pipeline order.
# mattes: JPEG decode and chroma key of every view; volume: PVH, threshold and histogram.
STAGES = ("mattes", "volume", "descriptor", "embedding", "placement")
# Batches up to this size run the back end on one thread (torch, BLAS, OpenMP): splitting one
# small frame across threads costs more in synchronisation than it saves (on a busy 2-core machine
# at the quick profile's sizes, CNN1-small and the facing's alignment ran many times slower on two).
ONE_THREAD_FRAMES = 8
_THREADPOOLS: list[Any] = []  # one threadpoolctl controller, made on first use (it scans the loaded libraries)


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
        rotations: (F, 21, 4) float64 local rotations, unit wxyz, or None (REG regresses positions only).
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


@dataclass
class Estimator:
    """One Table 2 method, fitted; see the module docstring.

    Attributes:
        method: one of ``METHODS``.
        representation: the ``representation`` config (nested as the YAML) of the front end.
        skeleton: (21, 3) metres, bone offsets used for a capture that carries none (training frames' mean).
        network: CNN1 (embeddings) or CNN2 (REG); None for MEAN.
        descriptor_layer: CNN1's descriptor layer (``fc1``/``fc2``) for embeddings.
        embedding: the fitted NN/PLE/GP/GPLVM embedding (``mvvbench.embeddings``).
        mean_pose: (21, 4) wxyz for MEAN.
        facing: the facing model, or None (``table2.yaw: none``, and REG).
        placement: the root placement (not REG).
        info: provenance (table, row, params, run), kept in ``estimator.json``.
    """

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
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        needs = {
            "network": self.method != "MEAN",
            "embedding": self.method in EMBEDDINGS,
            "mean_pose": self.method == "MEAN",
            "placement": self.method != "REG",
        }
        missing = [name for name, needed in needs.items() if needed and getattr(self, name) is None]
        if missing:
            raise ValueError(f"a {self.method} estimator needs {missing}")
        self.skeleton = np.asarray(self.skeleton, dtype=np.float64)
        if self.skeleton.shape != (21, 3):
            raise ValueError(f"expected skeleton bone offsets (21, 3), got {self.skeleton.shape}")

    # ---- the front end -------------------------------------------------------------------

    def front_end(self, capture: Any) -> Any:
        """The :class:`~mvvbench.volume.pipeline.FrontEnd` of an open capture, as the features stage builds it."""
        from mvvbench.volume.features import capture_front_end, representation_config

        return capture_front_end(capture, representation_config(self.representation))

    def frame_volume(self, front: Any, encoded: list[bytes], times: StageTimes | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One frame's encoded views -> ((K, N, N) float32 histogram, (3,) float64 centroid, world metres)."""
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
            histograms: (F, K, N, N) float32 spherical histograms.
            centroids: (F, 3) float64 volume centroids, world metres.
            bone_offsets: (F, 21, 3) or (21, 3) the performer's bone offsets, metres (default ``skeleton``).
            times: accumulates the seconds of each stage.
        """
        times = times or StageTimes()
        histograms = np.asarray(histograms, dtype=np.float32)
        centroids = np.asarray(centroids, dtype=np.float64)
        if histograms.ndim != 4 or centroids.shape != (len(histograms), 3):
            raise ValueError(f"expected histograms (F, K, N, N) and centroids (F, 3), got {histograms.shape}, {centroids.shape}")
        frames = len(histograms)
        bones = self.skeleton if bone_offsets is None else np.asarray(bone_offsets, dtype=np.float64)
        bones = np.broadcast_to(bones, (frames, 21, 3))
        if self.method == "REG":
            from mvvbench.models.inference import predict_positions

            with times.timing("descriptor"), _small_batch_threads(frames):
                positions = predict_positions(self.network, histograms, centroids=centroids, progress=False)
            return Estimates(positions.astype(np.float64))
        with _small_batch_threads(frames):
            return self._embedded(histograms, centroids, bones, times)

    def _embedded(self, histograms: np.ndarray, centroids: np.ndarray, bones: np.ndarray, times: StageTimes) -> Estimates:
        """The back end of the rotation methods (NN, PLE, GP, GPLVM, MEAN); see :meth:`estimate`."""
        frames = len(histograms)
        descriptors = None
        if self.method in EMBEDDINGS:
            from mvvbench.models.descriptors import extract

            with times.timing("descriptor"):
                descriptors = extract(self.network, histograms, self.descriptor_layer, progress=False).astype(np.float32)
        from mvvbench.embeddings.base import predicts_std

        variance = None
        with times.timing("embedding"):
            if self.method == "MEAN":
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

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {"skeleton": self.skeleton}
        settings: dict[str, Any] = {
            "format": FORMAT_VERSION,
            "method": self.method,
            "representation": self.representation,
            "descriptor_layer": self.descriptor_layer,
            "info": self.info,
            "root": None if self.placement is None else self.placement.root,
        }
        if self.network is not None:
            save_model(self.network, folder / NETWORK_FILE)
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

        folder = Path(folder)
        settings_path = folder / ESTIMATOR_FILE
        if not settings_path.is_file():
            raise FileNotFoundError(f"{folder}: not an estimator folder (no {ESTIMATOR_FILE})")
        settings = json.loads(settings_path.read_text())
        if settings.get("format") != FORMAT_VERSION:
            raise ValueError(f"{settings_path}: estimator format {settings.get('format')!r}, this mvvbench reads {FORMAT_VERSION}")
        arrays = dict(np.load(folder / ARRAYS_FILE, allow_pickle=False))
        network = load_model(folder / NETWORK_FILE) if (folder / NETWORK_FILE).is_file() else None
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
            settings["method"],
            settings["representation"],
            arrays["skeleton"],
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


# ---- MLflow pyfunc ----------------------------------------------------------------------

ARTIFACT_KEY = "estimator"


class EstimatorModel(mlflow.pyfunc.PythonModel):
    """``mlflow.pyfunc`` wrapper of an :class:`Estimator` (artifact ``estimator``: its folder).

    ``predict`` takes a DataFrame with a ``capture`` column (a capture path: its cameras and
    volume, and its frames) and optional ``frame`` (int: that frame only) and ``views`` (list of
    one frame's encoded JPEG/PNG views, camera order, instead of the capture's images) columns.
    It returns one row per frame: ``frame_index``, ``positions_m`` (63 floats: 21 joints x, y, z,
    world metres), ``rotations_wxyz`` (84 floats, or None for REG) and ``variance`` (NaN without).
    A capture without ``frame`` is estimated in one batch, as Table 2 evaluates it.
    """

    # The explicit signature() is the schema: no type-hint validation (MLflow reads this flag in
    # PythonModel.__init_subclass__ and otherwise warns that predict has no type hints).
    _skip_type_hint_validation = True

    def __init__(self, estimator: Estimator | None = None) -> None:
        self.estimator = estimator

    def load_context(self, context: Any) -> None:
        self.estimator = Estimator.load(context.artifacts[ARTIFACT_KEY])

    # No annotations on predict: MLflow would read them as a second schema.
    def predict(self, context, model_input, params=None):  # noqa: ANN001, ANN201
        import pandas as pd

        from mvvbench.capture.reader import open_capture

        rows = []
        fronts: dict[str, Any] = {}  # one front end (projection map) per capture of the input
        for record in pd.DataFrame(model_input).to_dict("records"):
            frame, views = record.get("frame"), record.get("views")
            with open_capture(record["capture"]) as capture:
                if not _missing(views):
                    if str(capture.path) not in fronts:
                        fronts[str(capture.path)] = self.estimator.front_end(capture)
                    histogram, centroid = self.estimator.frame_volume(fronts[str(capture.path)], [bytes(v) for v in views])
                    index = np.array([-1 if _missing(frame) else int(frame)])
                    bones = None if _missing(frame) else capture_bone_offsets(capture, index, self.estimator.skeleton)
                    estimates = self.estimator.estimate(histogram[None], centroid[None], bones)
                else:
                    index = np.arange(capture.frame_count) if _missing(frame) else np.array([int(frame)])
                    estimates = self.estimator.estimate_capture(capture, frames=index)
            rows += estimate_rows(index, estimates)
        return pd.DataFrame(rows, columns=list(OUTPUT_COLUMNS))


def _missing(value: Any) -> bool:
    """An absent optional input column value (None, or pandas' NaN for a missing cell)."""
    return value is None or (isinstance(value, float) and np.isnan(value))


OUTPUT_COLUMNS = ("frame_index", "positions_m", "rotations_wxyz", "variance")


def estimate_rows(frame_index: np.ndarray, estimates: Estimates) -> list[dict[str, Any]]:
    """One output row per frame (``EstimatorModel.predict``'s columns)."""
    rows = []
    for k, frame in enumerate(frame_index):
        rotations = None if estimates.rotations is None else estimates.rotations[k].reshape(-1).tolist()
        variance = np.nan if estimates.variance is None else float(estimates.variance[k])
        rows.append(
            {
                "frame_index": int(frame),
                "positions_m": estimates.positions[k].reshape(-1).tolist(),
                "rotations_wxyz": rotations,
                "variance": variance,
            }
        )
    return rows


def signature() -> Any:
    """The pyfunc signature: input columns ``capture``, ``frame``, ``views``; output as ``estimate_rows``."""
    from mlflow.models import ModelSignature
    from mlflow.types.schema import Array, ColSpec, DataType, Schema

    inputs = Schema(
        [
            ColSpec(DataType.string, "capture"),
            ColSpec(DataType.long, "frame", required=False),
            ColSpec(Array(DataType.binary), "views", required=False),
        ]
    )
    outputs = Schema(
        [
            ColSpec(DataType.long, "frame_index"),
            ColSpec(Array(DataType.double), "positions_m"),
            ColSpec(Array(DataType.double), "rotations_wxyz", required=False),
            ColSpec(DataType.double, "variance", required=False),
        ]
    )
    return ModelSignature(inputs=inputs, outputs=outputs)


def load_estimator(uri: str, *, tracking_uri: str | None = None) -> Estimator:
    """An estimator from ``models:/NAME/VERSION``, ``runs:/RUN/PATH``, an MLflow model folder
    (holding ``MLmodel``) or an estimator folder (holding ``estimator.json``)."""
    local = Path(uri).expanduser()
    if local.is_dir() and (local / ESTIMATOR_FILE).is_file():
        return Estimator.load(local)
    if not uri.startswith(("models:/", "runs:/")) and not (local / "MLmodel").is_file():
        raise FileNotFoundError(f"{uri}: neither models:/NAME/VERSION, runs:/RUN/PATH, an MLflow model folder nor an estimator folder")
    with mlflow_store(tracking_uri):
        model = mlflow.pyfunc.load_model(str(local) if local.is_dir() else uri)
    wrapped = model.unwrap_python_model()
    if not isinstance(wrapped, EstimatorModel):
        raise ValueError(f"{uri}: an MLflow model, but not an mvvbench estimator ({type(wrapped).__name__})")
    return wrapped.estimator


@contextmanager
def mlflow_store(tracking_uri: str | None, *, experiment_id: str | None = None) -> Iterator[None]:
    """MLflow's fluent API (tracking and registry) on ``tracking_uri`` (None: as it is) and, for
    logged models, ``experiment_id``, with no artifact progress bars; all restored afterwards.

    Restored as they were, not as MLflow resolves them: ``set_tracking_uri``/``set_registry_uri``
    also export ``MLFLOW_TRACKING_URI``/``MLFLOW_REGISTRY_URI``, and setting a resolved default
    back would pin it for the rest of the process (a later cell's ``${oc.env:MLFLOW_TRACKING_URI}``
    would read it).
    """
    from mlflow.tracking._model_registry import utils as registry_utils
    from mlflow.tracking._tracking_service import utils as tracking_utils

    environment = {"MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR": "false"}
    if experiment_id is not None:
        environment["MLFLOW_EXPERIMENT_ID"] = experiment_id  # where Model.log creates the logged model
    saved_env = {k: os.environ.get(k) for k in (*environment, "MLFLOW_TRACKING_URI", "MLFLOW_REGISTRY_URI")}
    saved = tracking_utils._tracking_uri, registry_utils._registry_uri
    os.environ.update(environment)
    try:
        if tracking_uri is not None:
            mlflow.set_tracking_uri(tracking_uri)
            mlflow.set_registry_uri(tracking_uri)
        yield
    finally:
        if tracking_utils._tracking_uri != saved[0]:
            mlflow.set_tracking_uri(saved[0])  # also resets the tracer provider, as MLflow does
        registry_utils._registry_uri = saved[1]
        for key, value in saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
