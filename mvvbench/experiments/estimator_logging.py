"""Table 2 cells log their estimator as an MLflow model and register it (``tracking.log_models``).

:func:`with_estimator_logging` puts a stage after a cell's evaluation stage. It is not stored
(like the features stage), so it runs every time the cell is tracked: it rebuilds the
:class:`~mvvbench.estimate.model.Estimator` from the stages the cell resolved (their folders in
the stage store), checks that it gives the evaluated estimates on the first test frames' stored
histograms, logs it with ``mlflow.pyfunc`` into the cell's run (found by its running status and
``mvvbench.cell_digest`` tag) and registers it as ``mvvbench-<table>-<method>-fc<width>-<dyn|fixed>``.
Its output folder is the evaluation stage's, so the cell reads its metrics as before.
"""

from __future__ import annotations

import pickle
import tempfile
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mvvbench.base.stages import Stage, StageInputs, combined_digest
from mvvbench.estimate.model import Estimator, FacingModel, Placement, mlflow_store

MODEL_NAME = "estimator"  # the logged model's name inside the run
REPRODUCTION_FRAMES = 16  # test frames the logged estimator is checked on against the evaluated estimates
MODEL_CODE = Path(__file__).parents[1] / "estimate" / "pyfunc_model.py"  # logged as code, not as a pickle of the wrapper
# Runtime requirements written into the MLmodel (explicit: inferring them imports and times the model).
REQUIREMENTS = (
    "mvvbench",
    "torch",
    "numpy",
    "scipy",
    "scikit-learn",
    "gpytorch",
    "opencv-python-headless",
    "mcap",
    "mcap-protobuf-support",
    "foxglove-schemas-protobuf",
    "pandas",
)


def registered_name(table: str, method: str, fc: int, dynthresh: bool) -> str:
    """The Model Registry name of a cell's method, e.g. ``mvvbench-table2-NN-fc1024-dyn``."""
    return f"mvvbench-{table}-{method}-fc{fc}-{'dyn' if dynthresh else 'fixed'}"


def _collect(stage: Stage, found: dict[str, Stage]) -> None:
    for value in stage.inputs.values():
        if isinstance(value, Stage) and value.name not in found:
            found[value.name] = value
            _collect(value, found)


def with_estimator_logging(
    evaluate: Stage, *, table: str, row: str, method: str, representation: Mapping[str, Any], fc: int, dynthresh: bool, tracking_uri: str
) -> Stage:
    """The stage that logs the estimator of the cell ending in ``evaluate`` (module docstring)."""
    estimate = evaluate.inputs["estimate"]
    stages: dict[str, Stage] = {"estimate": estimate}
    _collect(estimate, stages)
    inputs = {
        "evaluate": evaluate,
        **{name: stages[name] for name in ("estimate", "descriptors", "cnn1", "cnn2", "facing") if name in stages},
    }
    inputs["features"] = evaluate.inputs["features"]
    config = {
        "table": table,
        "row": row,
        "method": method,
        "representation": dict(representation),
        "registered_name": registered_name(table, method, fc, dynthresh),
        "fc": fc,
        "dynthresh": dynthresh,
        "placement": dict(estimate.config),
        "facing": dict(stages["facing"].config) if "facing" in stages else None,
        "layer": stages["descriptors"].config["layer"] if "descriptors" in stages else None,
    }
    stage = Stage("estimator_model", "1", config, inputs, _log_cell_estimator, stored=False, display={"tracking_uri": tracking_uri})
    stage.display = {**stage.display, "cell_digest": _LazyDigest(table, row, stage)}
    return stage


class _LazyDigest:
    """The digest of the cell whose final stage is ``stage`` (known once the stage exists)."""

    def __init__(self, table: str, row: str, stage: Stage) -> None:
        self.table, self.row, self.stage = table, row, stage

    def __str__(self) -> str:
        return combined_digest(self.table, self.row, self.stage.digest)


def build_estimator(config: Mapping[str, Any], paths: Mapping[str, Path]) -> tuple[Estimator, np.ndarray]:
    """The cell's estimator from its stages' folders, and the test frames (indices into the features)."""
    from mvvbench.embeddings.floors import mean_pose
    from mvvbench.embeddings.positions import mean_root_offset
    from mvvbench.embeddings.yaw import longitude_spectra, yaw_of
    from mvvbench.experiments.ballet_split import fitting_rotations, split_frames
    from mvvbench.experiments.common import load_features
    from mvvbench.models.train import load_model

    method, placement_config = config["method"], config["placement"]
    features = load_features(paths["features"])
    train, test = split_frames(features, placement_config, str(paths["features"]))
    rotations = np.asarray(features.local_rotations, dtype=np.float64)[train]
    bones = np.asarray(features.bone_offsets, dtype=np.float64)[train]
    centroids = np.asarray(features.centroids, dtype=np.float64)[train]
    info = {
        "table": config["table"],
        "row": config["row"],
        "fc": config["fc"],
        "dynthresh": config["dynthresh"],
        "test_sequences": list(placement_config["test_sequences"]),
        "registered_name": config["registered_name"],
    }
    common = {"method": method, "representation": config["representation"], "skeleton": bones.mean(axis=0), "info": info}
    if method == "REG":
        return Estimator(**common, network=load_model(paths["cnn2"] / "model.ckpt")), test
    facing = None
    if config["facing"] is not None:
        facing_config = config["facing"]
        train_descriptors = None
        candidates = facing_config.get("candidates")
        if candidates is not None:
            descriptors = np.load(paths["descriptors"] / "descriptors.npy", mmap_mode="r")
            train_descriptors, candidates = np.asarray(descriptors[train]), min(int(candidates), len(train))
        bands = facing_config["latitude_bands"]
        facing = FacingModel(
            longitude_spectra(features.histograms, frames=train, latitude_bands=bands),
            yaw_of(rotations[:, 0]),
            min(int(facing_config["neighbours"]), len(train)),
            bands,
            candidates,
            train_descriptors,
        )
    root = placement_config["root"]
    placement = Placement(root)
    if root == "centroid_plus_train_offset":
        placement.mean_offset = mean_root_offset(np.asarray(features.joint_positions)[train], centroids)
    elif root == "centroid_plus_pose_offset":
        from mvvbench.embeddings.root_offset import PoseRootOffset

        hips = np.asarray(features.joint_positions, dtype=np.float64)[train, 0]
        placement.pose_offset = PoseRootOffset().fit(rotations, bones, hips, centroids)
    if method == "MEAN":
        pose = mean_pose(fitting_rotations(rotations, placement_config["yaw"]))
        return Estimator(**common, mean_pose=pose, facing=facing, placement=placement), test
    with open(paths["estimate"] / "model.pkl", "rb") as stream:
        embedding = pickle.load(stream)  # the embedding stage's own output
    network = load_model(paths["cnn1"] / "model.ckpt")
    estimator = Estimator(
        **common, network=network, descriptor_layer=config["layer"], embedding=embedding, facing=facing, placement=placement
    )
    return estimator, test


def reproduction_error_m(estimator: Estimator, paths: Mapping[str, Path], test: np.ndarray, *, frames: int = REPRODUCTION_FRAMES) -> float:
    """Largest joint-position difference (metres) between the estimator on the first ``frames`` test
    frames' stored histograms and the estimates the cell evaluated for them (each frame is
    estimated on its own, so a prefix checks the same computation at a fraction of the cost)."""
    from mvvbench.experiments.common import load_features

    features = load_features(paths["features"])
    evaluated = np.load(paths["estimate"] / "estimate.npz")
    if not np.array_equal(evaluated["frames"], test):
        raise ValueError(f"{paths['estimate']}: the evaluated estimate covers other frames than the split")
    rows = test[:frames]
    if not len(rows):
        return 0.0
    ours = estimator.estimate(
        np.asarray(features.histograms[rows]), np.asarray(features.centroids)[rows], np.asarray(features.bone_offsets)[rows]
    )
    return float(np.nanmax(np.abs(ours.positions - evaluated["positions_est"][: len(rows)])))


def log_estimator(
    estimator: Estimator,
    *,
    tracking_uri: str,
    run_id: str,
    registered_model_name: str | None = None,
    metadata: Mapping[str, Any] | None = None,
) -> tuple[Any, str | None]:
    """Log ``estimator`` as the pyfunc model ``estimator`` of run ``run_id`` and register it under
    ``registered_model_name`` (if given); returns MLflow's ModelInfo and the registered version."""
    import mlflow
    from mlflow.models import Model

    from mvvbench.estimate.model import ARTIFACT_KEY, signature

    client = mlflow.MlflowClient(tracking_uri, registry_uri=tracking_uri)
    experiment_id = client.get_run(run_id).info.experiment_id
    with tempfile.TemporaryDirectory() as tmp, mlflow_store(tracking_uri, experiment_id=experiment_id), warnings.catch_warnings():
        # MLflow's advice to pass an input example: one would be a capture path, run at logging time.
        warnings.filterwarnings("ignore", message=".*input example was not provided", category=UserWarning)
        folder = estimator.save(Path(tmp) / "estimator")
        info = Model.log(
            artifact_path=None,
            name=MODEL_NAME,
            flavor=mlflow.pyfunc,
            run_id=run_id,
            python_model=str(MODEL_CODE),
            artifacts={ARTIFACT_KEY: str(folder)},
            signature=signature(),
            pip_requirements=list(REQUIREMENTS),
            metadata={"mvvbench_method": estimator.method, **(metadata or {})},
        )
        if registered_model_name is None:
            return info, None
        # Inside the store's context: the registry resolves the models:/ source through it.
        return info, str(register(client, registered_model_name, info, run_id, estimator).version)


def register(client: Any, name: str, info: Any, run_id: str, estimator: Estimator) -> Any:
    """A new version of registered model ``name`` (created if absent) for the logged model ``info``."""
    from mlflow.exceptions import MlflowException

    table, row = estimator.info.get("table", "table2"), estimator.info.get("row", estimator.method)
    try:
        client.create_registered_model(
            name,
            description=f"mvvbench {table} {row} estimator (fc {estimator.info.get('fc')},"
            f" dynamic threshold {estimator.info.get('dynthresh')}): `mvvbench estimate"
            f" CAPTURE model=models:/{name}/VERSION output=estimates.mcap`",
        )
    except MlflowException as error:
        # Registered already (by an earlier cell, or by a cell running beside this one).
        if error.error_code not in ("RESOURCE_ALREADY_EXISTS", "ALREADY_EXISTS"):
            raise
    tags = {k: str(v) for k, v in estimator.info.items() if k in ("table", "row", "fc", "dynthresh", "test_sequences")}
    return client.create_model_version(
        name, source=f"models:/{info.model_id}", run_id=run_id, tags=tags, model_id=info.model_id, await_creation_for=0
    )


def _running_cell(tracking_uri: str, cell_digest: str) -> str:
    """The run id of the running cell run tagged ``cell_digest`` (the one this process opened)."""
    from mvvbench.base import tracking_store

    client = tracking_store.client_for(tracking_uri)
    experiments = [e.experiment_id for e in client.search_experiments()]
    runs = tracking_store.search_runs(client, experiments, tags={tracking_store.TAG_CELL_DIGEST: cell_digest}, status="RUNNING")
    if len(runs) != 1:
        raise RuntimeError(
            f"estimator logging: expected one running cell run of digest {cell_digest[:12]}, found {len(runs)}"
            " (set tracking.log_models=none to run the cell without it)"
        )
    return runs[0].info.run_id


def _log_cell_estimator(inputs: StageInputs) -> Path:
    config, paths = inputs.config, inputs.paths
    start = time.perf_counter()
    estimator, test = build_estimator(config, paths)
    error = reproduction_error_m(estimator, paths, test)
    run_id = _running_cell(str(config["tracking_uri"]), str(config["cell_digest"]))
    _, version = log_estimator(
        estimator,
        tracking_uri=str(config["tracking_uri"]),
        run_id=run_id,
        registered_model_name=config["registered_name"],
        metadata={"reproduction_max_error_m": error},
    )
    print(
        f"[mvvbench] {config['table']} {config['row']}: estimator logged as models:/{config['registered_name']}/{version}"
        f" ({time.perf_counter() - start:.1f} s; reproduces the evaluated joints to {error:.1e} m)"
    )
    return paths["evaluate"]


LOG_MODELS = ("all", "paper_split", "none")


def estimator_logging(cfg: Any, evaluate: Stage, method: str, *, paper_split: bool) -> Stage:
    """A Table 2 cell's final stage: ``evaluate``, followed by :func:`with_estimator_logging`
    when the method is an estimator (not ORACLE) and ``tracking.log_models`` asks for this cell:
    ``all`` cells, the ``paper_split`` cells only (the models a user takes to new captures: one per
    method, FC width and threshold, rather than one per cross-validation fold too), or ``none``."""
    from mvvbench.estimate.model import METHODS
    from mvvbench.experiments.common import container

    log_models = str(cfg.get("tracking", {}).get("log_models", "none"))
    if log_models not in LOG_MODELS:
        raise ValueError(f"tracking.log_models must be one of {LOG_MODELS}, got {log_models!r}")
    if method not in METHODS or log_models == "none" or (log_models == "paper_split" and not paper_split):
        return evaluate
    representation = container(cfg.representation)
    return with_estimator_logging(
        evaluate,
        table="table2",
        row=method,
        method=method,
        representation=representation,
        fc=int(cfg.model.fc),
        dynthresh=bool(representation["dynthresh"]["enabled"]),
        tracking_uri=str(cfg.tracking_uri),
    )
