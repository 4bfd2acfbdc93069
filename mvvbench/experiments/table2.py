"""Table 2 (sec. 4.3): pose estimation on Ballet, 4 sequences for training and 1 for testing.

Methods: NN, PLE, GP, GPLVM embed descriptors of Ballet frames, from the CNN1 trained on ROM
(the same CNN1 for every method of one FC width and threshold setting: trained once), into
local joint rotations fitted on the training sequences' ground truth; joint positions follow
by forward kinematics over the performer's bone offsets, rooted at the volume centroid. REG is
CNN2 trained on the Ballet training sequences to regress positions directly. Errors on the
test sequence: angle (deg; not REG), position (mm), per-frame curves and temporal jitter.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from mvvbench.experiments.cache import StageCache
from mvvbench.experiments.common import (
    capture_datasets,
    cnn1_stage,
    container,
    dataset_features,
    descriptors_stage,
    load_features,
    training_config,
    write_metrics,
)
from mvvbench.experiments.figures import per_frame_errors_png
from mvvbench.experiments.runner import ARTIFACTS_DIR, Cell
from mvvbench.experiments.stages import Stage, StageInputs

METHODS = ("NN", "PLE", "GP", "GPLVM", "REG")


def _split(features: Any, test_sequences: int, source: str) -> tuple[np.ndarray, np.ndarray]:
    """(train frames, test frames) by sequence; test frames in capture order (sequence, frame)."""
    from mvvbench.models.data import HistogramSet, split_by_sequence

    data = HistogramSet.from_features(features, source=source)
    train, test = split_by_sequence(data, test_sequences)
    order = np.lexsort((np.asarray(features.frame_index)[test.frames], np.asarray(features.sequence)[test.frames]))
    return np.sort(train.frames), test.frames[order]


def _embed(inputs: StageInputs) -> dict[str, Any]:
    from mvvbench.embeddings.positions import joint_positions_from_rotations, mean_root_offset

    config = inputs.config
    features = load_features(inputs.paths["features"])
    train, test = _split(features, config["test_sequences"], str(inputs.paths["features"]))
    descriptors = np.load(inputs.paths["descriptors"] / "descriptors.npy", mmap_mode="r")
    rotations = np.asarray(features.local_rotations)
    from mvvbench.embeddings import make_embedding

    embedding = make_embedding(config["embedding"]).fit(np.asarray(descriptors[train]), rotations[train])
    variance = None
    if hasattr(embedding, "predict_with_variance"):
        q_est, variance = embedding.predict_with_variance(np.asarray(descriptors[test]))
    else:
        q_est = embedding.predict(np.asarray(descriptors[test]))
    centroids = np.asarray(features.centroids)
    root_offset = None
    if config["root"] == "centroid_plus_train_offset":
        root_offset = mean_root_offset(np.asarray(features.joint_positions)[train], centroids[train])
    positions = joint_positions_from_rotations(
        q_est, np.asarray(features.bone_offsets)[test], centroids[test], root_offset=root_offset
    )
    out = inputs.work.out_dir
    arrays = {"frames": test, "q_est": q_est, "positions_est": positions}
    if variance is not None:
        arrays["variance"] = np.asarray(variance, dtype=np.float64)
    np.savez(out / "estimate.npz", **arrays)
    with open(out / "model.pkl", "wb") as stream:
        pickle.dump(embedding, stream)
    return {"train_frames": len(train), "test_frames": len(test)}


def _fit_cnn2(inputs: StageInputs) -> dict[str, Any]:
    from mvvbench.models.data import HistogramSet
    from mvvbench.models.train import fit_cnn2, save_model

    config = inputs.config
    features = load_features(inputs.paths["features"])
    train, _ = _split(features, config["test_sequences"], str(inputs.paths["features"]))
    data = HistogramSet.from_features(features, source=str(inputs.paths["features"])).subset(train)
    fit_cfg = {**config["fit"], "train": {**config["fit"]["train"], "enable_progress_bar": config["progress"],
                                          "num_workers": 0}}  # fmt: skip
    model = fit_cnn2(data, None, fit_cfg, checkpoint_dir=inputs.work.checkpoint_dir, logger=inputs.logger)
    save_model(model, inputs.work.out_dir / "model.ckpt")
    return {"train_frames": len(data)}


def _regress(inputs: StageInputs) -> dict[str, Any]:
    from mvvbench.models.inference import predict_positions
    from mvvbench.models.train import load_model

    features = load_features(inputs.paths["features"])
    _, test = _split(features, inputs.config["test_sequences"], str(inputs.paths["features"]))
    model = load_model(inputs.paths["cnn2"] / "model.ckpt")
    positions = predict_positions(model, features.histograms[test], centroids=np.asarray(features.centroids)[test],
                                  progress=inputs.config["progress"])  # fmt: skip
    np.savez(inputs.work.out_dir / "estimate.npz", frames=test, positions_est=positions.astype(np.float64))
    return {"test_frames": len(test)}


def _evaluate(inputs: StageInputs) -> None:
    from mvvbench.evaluation import per_frame_angle_error_deg, per_frame_position_error_mm, pose_error_summary

    features = load_features(inputs.paths["features"])
    estimate = np.load(inputs.paths["estimate"] / "estimate.npz")
    frames = estimate["frames"]
    p_est = estimate["positions_est"]
    p_true = np.asarray(features.joint_positions, dtype=np.float64)[frames]
    has_angles = "q_est" in estimate.files
    q_true = np.asarray(features.local_rotations, dtype=np.float64)[frames] if has_angles else None
    q_est = estimate["q_est"] if has_angles else None
    metrics = pose_error_summary(p_est, p_true, q_est, q_true)
    if "variance" in estimate.files:
        metrics["mean_predictive_variance"] = float(np.mean(estimate["variance"]))
    out = inputs.work.out_dir
    write_metrics(out, metrics)
    artifacts = out / ARTIFACTS_DIR
    artifacts.mkdir()
    frame_index = np.asarray(features.frame_index)[frames]
    position = per_frame_position_error_mm(p_est, p_true)
    angle = per_frame_angle_error_deg(q_est, q_true) if has_angles else None
    with open(artifacts / "per_frame_errors.csv", "w") as stream:
        stream.write("frame_index,angle_error_deg,position_error_mm\n")
        for i, frame in enumerate(frame_index):
            angle_text = "" if angle is None else f"{angle[i]:.6f}"
            stream.write(f"{int(frame)},{angle_text},{position[i]:.6f}\n")
    per_frame_errors_png(frame_index, position, angle, artifacts / "per_frame_errors.png", title=inputs.config["title"])
    np.savez(artifacts / "predictions.npz", frame_index=frame_index.astype(np.int64),
             positions_est=p_est.astype(np.float64), positions_true=p_true)  # fmt: skip


def build_cell(cfg: DictConfig, cache: StageCache) -> Cell:
    """The Table 2 cell of ``table2.method``, ``model.fc`` and ``representation.dynthresh.enabled``."""
    method = str(cfg.table2.method)
    if method not in METHODS:
        raise ValueError(f"table2.method must be one of {METHODS}, got {method!r}")
    representation = container(cfg.representation)
    if representation["kind"] != "spatial":
        raise ValueError(f"table2 needs spatial histograms (representation kind 'spatial'), got {representation['kind']!r}")
    data_dir = Path(cfg.data_dir)
    ballet = capture_datasets("ballet", data_dir / cfg.experiment.ballet_captures)
    ballet_features = dataset_features(cfg, ballet, cache.root)
    split = {"test_sequences": int(cfg.experiment.ballet_test_sequences)}
    display = {"progress": bool(cfg.experiment.progress)}
    fc = int(cfg.model.fc)
    datasets: list[tuple[Any, str]] = []
    if method == "REG":
        cnn2_config = {**split, "fit": training_config(cfg, "regression_model")}
        cnn2 = Stage("cnn2", "1", cnn2_config, {"features": ballet_features}, _fit_cnn2, trains=True, display=display)
        estimate = Stage("cnn2_positions", "1", split, {"cnn2": cnn2, "features": ballet_features}, _regress,
                         display=display)  # fmt: skip
    else:
        (rom,) = capture_datasets("rom", data_dir / cfg.experiment.rom_capture)
        datasets.append((rom, "train (CNN1)"))
        cnn1 = cnn1_stage(cfg, dataset_features(cfg, [rom], cache.root))
        descriptors = descriptors_stage(cfg, cnn1, ballet_features)
        name = method.lower()
        embedding = {"method": name, name: container(cfg.embedding[name])}  # conf/embedding/<name>.yaml
        embed_config = {**split, "embedding": embedding, "root": str(cfg.table2.root)}
        estimate = Stage("embedding", "1", embed_config, {"descriptors": descriptors, "features": ballet_features},
                         _embed)  # fmt: skip
    dynthresh = bool(representation["dynthresh"]["enabled"])
    title = f"{method}, FC {fc}, dynamic threshold {'on' if dynthresh else 'off'}"
    evaluate = Stage("table2_evaluate", "1", {"title": title}, {"estimate": estimate, "features": ballet_features},
                     _evaluate)  # fmt: skip
    test_names = sorted(d.path.stem for d in ballet)[-split["test_sequences"] :]
    datasets += [(d, "test" if d.path.stem in test_names else "train") for d in ballet]
    test_capture = next(d.path for d in ballet if d.path.stem == test_names[-1])
    params = {"method": method, "fc": fc, "dynthresh": dynthresh}
    return Cell("table2", method, params, evaluate, tuple(datasets), test_capture)
