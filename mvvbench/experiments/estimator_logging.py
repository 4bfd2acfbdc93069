"""Table 2 cells log their estimator as an MLflow model and register it (``tracking.log_models``).

:func:`with_estimator_logging` puts a stage after a cell's evaluation stage. It is not stored
(like the features stage), so it runs every time the cell is tracked: it rebuilds the
:class:`~mvvbench.estimate.estimator.Estimator` from the stages the cell resolved (their folders in
the stage store), checks that it gives the evaluated estimates on the first test frames' stored
histograms, logs it with ``mlflow.pyfunc`` into the cell's run (the one the runner holds open,
``tracking.open_cell_run_id``) and registers it as ``mvvbench-<table>-<method>-fc<width>-<dyn|fixed>``
(:func:`registered_name`: one registered model per row, FC width and threshold setting).
What the estimator computes follows the method's declared kind (``mvvbench.base.methods``), never its name.
Its output folder is the evaluation stage's, so the cell reads its metrics as before.
"""

from __future__ import annotations

import json
import pickle
import re
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mvvbench.base import cell_names
from mvvbench.base.methods import Table2Method
from mvvbench.base.stages import Stage, StageInputs
from mvvbench.estimate.estimator import Estimator, FacingModel, Placement
from mvvbench.estimate.mlflow_model import log_estimator
from mvvbench.evaluation.metric_names import tracked_metrics
from mvvbench.experiments.runner import METRICS_FILE
from mvvbench.experiments.tracking import open_cell_run_id

TAG_REGISTRATION = "mvvbench.model_registration"  # a Table 2 cell run's tag: the version it registered, or why none
REPRODUCTION_FRAMES = 16  # test frames the logged estimator is checked on against the evaluated estimates
# Characters a registered name keeps from the method's name: MLflow refuses "/" and ":", and a
# models:/NAME/VERSION URI must stay one Hydra override word (no spaces, quotes or brackets).
_NAME_UNSAFE = re.compile(r"[^A-Za-z0-9_.+-]")


def registered_name(table: str, method: str, fc: int, dynthresh: bool) -> str:
    """The Model Registry name of a cell's row: ``mvvbench-<table>-<method>-fc<label>-<dyn|fixed>``
    (``mvvbench.base.cell_names``), the method's declared name with any character but letters, digits
    and ``_ . + -`` written as ``_`` (``mvvbench-table2-NN-fc1K-dyn``, ``mvvbench-table2-REG+FT-fc256-fixed``)."""
    width, threshold = cell_names.fc_label(fc), cell_names.threshold_label(dynthresh)
    return f"mvvbench-{table}-{_NAME_UNSAFE.sub('_', method)}-fc{width}-{threshold}"


def _collect(stage: Stage, found: dict[str, Stage]) -> None:
    for value in stage.inputs.values():
        if isinstance(value, Stage) and value.name not in found:
            found[value.name] = value
            _collect(value, found)


def with_estimator_logging(
    evaluate: Stage,
    *,
    table: str,
    row: str,
    method: str,
    kind: str,
    representation: Mapping[str, Any],
    fc: int,
    dynthresh: bool,
    tracking_uri: str,
    ui_url: str,
) -> Stage:
    """The stage that logs the estimator of the cell ending in ``evaluate`` (module docstring);
    ``method`` is the row's declared name, ``kind`` its Table 2 kind (what the estimator computes)."""
    estimate = evaluate.inputs["estimate"]
    stages: dict[str, Stage] = {"estimate": estimate}
    _collect(estimate, stages)
    inputs = {
        "evaluate": evaluate,
        **{name: stages[name] for name in ("estimate", "descriptors", "cnn1", "cnn2", "vox", "facing") if name in stages},
    }
    inputs["features"] = evaluate.inputs["features"]
    config = {
        "table": table,
        "row": row,
        "method": method,
        "kind": kind,
        "representation": dict(representation),
        "registered_name": registered_name(table, method, fc, dynthresh),
        "fc": fc,
        "dynthresh": dynthresh,
        "placement": dict(estimate.config),
        "facing": dict(stages["facing"].config) if "facing" in stages else None,
        "layer": stages["descriptors"].config["layer"] if "descriptors" in stages else None,
    }
    # Version 2: the estimator records its kind (estimator format 2); cells re-log theirs once.
    display = {"tracking_uri": tracking_uri, "ui_url": ui_url}
    return Stage("estimator_model", "2", config, inputs, _log_cell_estimator, stored=False, display=display)


def build_estimator(config: Mapping[str, Any], paths: Mapping[str, Path]) -> tuple[Estimator, np.ndarray]:
    """The cell's estimator from its stages' folders, and the test frames (indices into the features)."""
    from mvvbench.embeddings.floors import mean_pose
    from mvvbench.embeddings.positions import mean_root_offset
    from mvvbench.embeddings.yaw import longitude_spectra, yaw_of
    from mvvbench.experiments.ballet_split import fitting_rotations, split_frames
    from mvvbench.experiments.common import load_features
    from mvvbench.models.train import load_model

    kind, placement_config = config["kind"], config["placement"]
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
    common = {
        "kind": kind,
        "method": config["method"],
        "representation": config["representation"],
        "skeleton": bones.mean(axis=0),
        "info": info,
    }
    if kind == "regression":
        return Estimator(**common, network=load_model(paths["cnn2"] / "model.ckpt")), test
    if kind == "volumetric":
        from mvvbench.models.vox_training import load_vox

        return Estimator(**common, network=load_vox(paths["vox"] / "model.ckpt"), mean_pose=mean_pose(rotations)), test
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
    if kind == "floor":
        pose = mean_pose(fitting_rotations(rotations, placement_config["yaw"]))
        return Estimator(**common, mean_pose=pose, facing=facing, placement=placement), test
    if kind != "embedding":
        raise ValueError(f"estimator logging: {config['method']} is of kind {kind!r}, which has no estimator")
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


def _log_cell_estimator(inputs: StageInputs) -> Path:
    config, paths = inputs.config, inputs.paths
    start = time.perf_counter()
    estimator, test = build_estimator(config, paths)
    error = reproduction_error_m(estimator, paths, test)
    run_id = open_cell_run_id()  # the cell's own run, which the runner holds open while its stages run
    _, version = log_estimator(
        estimator,
        tracking_uri=str(config["tracking_uri"]),
        run_id=run_id,
        registered_model_name=config["registered_name"],
        metadata={"reproduction_max_error_m": error},
    )
    describe_registration(config, run_id, str(version), json.loads((paths["evaluate"] / METRICS_FILE).read_text()))
    print(
        f"[mvvbench] {config['table']} {config['row']}: estimator logged as models:/{config['registered_name']}/{version}"
        f" ({time.perf_counter() - start:.1f} s; reproduces the evaluated joints to {error:.1e} m)"
    )
    return paths["evaluate"]


def describe_registration(config: Mapping[str, Any], run_id: str, version: str, metrics: Mapping[str, float]) -> None:
    """The registered version's description (its cell's figures, a link to its run, the command that
    uses it) and the run's tag :data:`TAG_REGISTRATION` naming the version."""
    from mvvbench.base import mlflow_links, tracking_store

    tracking_uri, name = str(config["tracking_uri"]), str(config["registered_name"])
    client = tracking_store.client_for(tracking_uri)
    run = client.get_run(run_id)
    base = mlflow_links.ui_base(tracking_uri, str(config["ui_url"]))
    figures = "\n".join(f"| {metric} | {value:.4g} |" for metric, value in sorted(tracked_metrics(metrics, str(config["table"])).items()))
    description = "\n".join(
        [
            f"mvvbench {config['table']} cell `{run.data.params.get('cell', config['row'])}`, fold {run.data.params.get('fold', '?')}:"
            f" [its run]({mlflow_links.run_page(base, run.info.experiment_id, run_id)}) (`{run.info.run_name}`).",
            "",
            "| metric (test sequences) | value |",
            "| :--- | ---: |",
            figures,
            "",
            f"Use: `mvvbench estimate CAPTURE model=models:/{name}/{version} output=estimates.mcap`",
        ]
    )
    client.update_model_version(name, version, description=description)
    client.set_tag(run_id, TAG_REGISTRATION, f"registered: models:/{name}/{version}")


def registration_note(cfg: Any, method: Table2Method, *, paper_split: bool, fold: str) -> str:
    """Why a Table 2 cell does or does not register its estimator (its run's tag :data:`TAG_REGISTRATION`;
    a registering cell's logging stage replaces it with the version it registered)."""
    log_models = str(cfg.tracking.log_models)
    if not method.is_estimator:
        return f"not registered: {method.name} is the {method.kind}, which reads the test frames' ground truth (no estimator to register)"
    if log_models == "none":
        return "not registered: tracking.log_models=none"
    if log_models == "paper_split" and not paper_split:
        return (
            f"not registered: tracking.log_models=paper_split registers one estimator per row, FC width and threshold,"
            f" the paper split's; this run is fold {fold} (tracking.log_models=all registers every fold's)"
        )
    return f"registering (tracking.log_models={log_models})"


LOG_MODELS = ("all", "paper_split", "none")


def estimator_logging(cfg: Any, evaluate: Stage, method: Table2Method, *, paper_split: bool) -> Stage:
    """A Table 2 cell's final stage: ``evaluate``, followed by :func:`with_estimator_logging`
    when the method is an estimator (``method.is_estimator``: not the oracle) and
    ``tracking.log_models`` asks for this cell: ``all`` cells, the ``paper_split`` cells only (the
    models a user takes to new captures: one per row, FC width and threshold, rather than one per
    cross-validation fold too), or ``none``."""
    from mvvbench.experiments.common import container

    log_models = str(cfg.tracking.log_models)
    if log_models not in LOG_MODELS:
        raise ValueError(f"tracking.log_models must be one of {LOG_MODELS}, got {log_models!r}")
    if not method.is_estimator or log_models == "none" or (log_models == "paper_split" and not paper_split):
        return evaluate
    representation = container(cfg.representation)
    return with_estimator_logging(
        evaluate,
        table="table2",
        row=method.name,
        method=method.name,
        kind=method.kind,
        representation=representation,
        fc=int(cfg.model.fc),
        dynthresh=bool(representation["dynthresh"]["enabled"]),
        tracking_uri=str(cfg.tracking_uri),
        ui_url=str(cfg.tracking.ui_url),
    )
