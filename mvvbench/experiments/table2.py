"""Table 2 (sec. 4.3): pose estimation on Ballet, 4 sequences for training and 1 for testing.

Methods: NN, PLE, GP, GPLVM embed descriptors of Ballet frames, from the CNN1 trained on ROM
(the same CNN1 for every method of one FC width and threshold setting: trained once), into
local joint rotations fitted on the training sequences' ground truth; joint positions follow
by forward kinematics over the performer's bone offsets, rooted at the volume centroid plus a
hips offset (``table2.root``; by default regressed on the estimated pose, in the performer's
facing frame, from the training frames: mvvbench.embeddings.root_offset). REG is
CNN2 trained on the Ballet training sequences to regress positions directly. Errors on the
test sequence: angle (deg; not REG), position (mm), per-frame curves, velocity and acceleration errors.

VOX (beyond the paper, ``table2_method=vox``: kind ``volumetric``) reads no histogram and no CNN1:
a 3D network (mvvbench.models.vox) trained on the training frames' occupancy cubes (the
representation kind ``cube`` its config picks) regresses the joints relative to the centroid;
its rotations are retargeted from those positions. It is trained once per fold and threshold.

Two reference rows need no CNN1: MEAN, the mean training pose (a floor: what learning
nothing from the descriptor gives), and ORACLE, the training pose nearest to the truth (a
ceiling: what retrieving training poses can reach at best; it is given the true facing).

Facing (``table2.yaw``): the descriptors are invariant to rotation about the vertical, but the
root rotation holds the performer's yaw. With ``histogram_shift`` (default), NN/PLE/GP/GPLVM
and MEAN are fitted on training rotations whose root yaw is taken out, and each test frame's
root yaw comes from the ``facing`` stage: the longitude shift aligning its spatial histogram
with its nearest training histograms (``table2.yaw_reference``: nearest over all training
frames after alignment, or among the embedding's nearest descriptors), added to their known
yaw (mvvbench.embeddings.yaw). ``none``: the raw rotations, yaw included, as the paper
states the method. REG regresses positions with a rotation-equivariant CNN2 (DA2 turns its
targets with the shift), so it is left as it is.

Split: ``experiment.fold`` ``paper`` tests on the last sequence by name, or a fold number of
``experiment.ballet_folds`` (leave-one-sequence-out by default) for cross-validation.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from mvvbench.base.content_store import StageCache
from mvvbench.base.methods import MethodDeclarationError, table2_method
from mvvbench.base.stages import Stage, StageInputs
from mvvbench.experiments.ballet_split import fitting_rotations, split_frames
from mvvbench.experiments.common import (
    capture_datasets,
    cnn1_stage,
    container,
    dataset_features,
    descriptors_stage,
    fit_sections,
    load_features,
    rom_held_out,
    training_config,
    training_display,
    write_metrics,
    write_training_summary,
)
from mvvbench.experiments.figures import per_frame_errors_png
from mvvbench.experiments.runner import ARTIFACTS_DIR, Cell


def _facing(inputs: StageInputs) -> dict[str, Any]:
    """The test frames' yaw: the longitude shift aligning each frame's histogram with training frames'."""
    from mvvbench.embeddings.nearest import DescriptorIndex
    from mvvbench.embeddings.yaw import estimate_yaw, longitude_spectra, yaw_of

    config = inputs.config
    features = load_features(inputs.paths["features"])
    train, test = split_frames(features, config, str(inputs.paths["features"]))
    histograms = features.histograms
    bands = config["latitude_bands"]
    query = longitude_spectra(histograms, frames=test, latitude_bands=bands)
    reference = longitude_spectra(histograms, frames=train, latitude_bands=bands)
    reference_yaw = yaw_of(np.asarray(features.local_rotations, dtype=np.float64)[train, 0])
    candidates = None
    if "descriptors" in inputs.paths:
        descriptors = np.load(inputs.paths["descriptors"] / "descriptors.npy", mmap_mode="r")
        index = DescriptorIndex(np.asarray(descriptors[train]))
        _, candidates = index.query(np.asarray(descriptors[test]), k=min(config["candidates"], len(train)))
    yaw = estimate_yaw(
        query,
        reference,
        reference_yaw,
        columns=histograms.shape[-1],
        neighbours=min(config["neighbours"], len(train)),
        candidates=candidates,
    )
    np.savez(inputs.work.out_dir / "yaw.npz", frames=test, yaw=yaw)
    return {"test_frames": len(test)}


def _place(
    inputs: StageInputs, features: Any, train: np.ndarray, test: np.ndarray, q_est: np.ndarray, extra: dict[str, np.ndarray] | None = None
) -> None:
    """Give ``q_est`` the estimated facing (if any), place it by FK at the configured root, save it."""
    from mvvbench.embeddings.positions import joint_positions_from_rotations, mean_root_offset
    from mvvbench.embeddings.yaw import with_root_yaw

    config = inputs.config
    if "facing" in inputs.paths:
        facing = np.load(inputs.paths["facing"] / "yaw.npz")
        if not np.array_equal(facing["frames"], test):
            raise ValueError(f"{inputs.paths['facing']}: the facing estimate covers other frames than this split")
        q_est = with_root_yaw(q_est, facing["yaw"])
    centroids = np.asarray(features.centroids, dtype=np.float64)
    bones = np.asarray(features.bone_offsets, dtype=np.float64)
    root_offset = None
    if config["root"] == "centroid_plus_train_offset":
        root_offset = mean_root_offset(np.asarray(features.joint_positions)[train], centroids[train])
    elif config["root"] == "centroid_plus_pose_offset":
        from mvvbench.embeddings.root_offset import PoseRootOffset

        rotations = np.asarray(features.local_rotations, dtype=np.float64)[train]
        hips = np.asarray(features.joint_positions, dtype=np.float64)[train, 0]
        model = PoseRootOffset().fit(rotations, bones[train], hips, centroids[train])
        root_offset = model.predict(q_est, bones[test])
    positions = joint_positions_from_rotations(q_est, bones[test], centroids[test], root_offset=root_offset)
    np.savez(inputs.work.out_dir / "estimate.npz", frames=test, q_est=q_est, positions_est=positions, **(extra or {}))


def _embed(inputs: StageInputs) -> dict[str, Any]:
    config = inputs.config
    features = load_features(inputs.paths["features"])
    train, test = split_frames(features, config, str(inputs.paths["features"]))
    descriptors = np.load(inputs.paths["descriptors"] / "descriptors.npy", mmap_mode="r")
    rotations = fitting_rotations(np.asarray(features.local_rotations, dtype=np.float64)[train], config["yaw"])
    from mvvbench.embeddings import make_embedding, predicts_std

    embedding = make_embedding(config["embedding"]).fit(np.asarray(descriptors[train]), rotations)
    extra = {}
    if predicts_std(embedding):
        q_est, std = embedding.predict(np.asarray(descriptors[test]), return_std=True)
        extra["variance"] = np.asarray(std, dtype=np.float64) ** 2
    else:
        q_est = embedding.predict(np.asarray(descriptors[test]))
    _place(inputs, features, train, test, q_est, extra)
    with open(inputs.work.out_dir / "model.pkl", "wb") as stream:
        pickle.dump(embedding, stream)
    return {"train_frames": len(train), "test_frames": len(test)}


def _mean_pose(inputs: StageInputs) -> dict[str, Any]:
    """MEAN (floor): the sign-aligned mean training pose for every test frame."""
    from mvvbench.embeddings.floors import mean_pose

    config = inputs.config
    features = load_features(inputs.paths["features"])
    train, test = split_frames(features, config, str(inputs.paths["features"]))
    pose = mean_pose(fitting_rotations(np.asarray(features.local_rotations, dtype=np.float64)[train], config["yaw"]))
    _place(inputs, features, train, test, np.repeat(pose[None], len(test), axis=0))
    return {"train_frames": len(train), "test_frames": len(test)}


def _oracle_pose(inputs: StageInputs) -> dict[str, Any]:
    """ORACLE (ceiling): per test frame, the training frame whose true rotations are closest
    (mean angle over the 21 joints, the root's yaw left out of the match), given the true yaw."""
    from mvvbench.embeddings.floors import nearest_pose_indices
    from mvvbench.embeddings.yaw import facing_free, with_root_yaw, yaw_of

    config = inputs.config
    features = load_features(inputs.paths["features"])
    train, test = split_frames(features, config, str(inputs.paths["features"]))
    rotations = np.asarray(features.local_rotations, dtype=np.float64)
    truth = facing_free(rotations[test])
    nearest, angle_deg = nearest_pose_indices(truth, facing_free(rotations[train]))
    q_est = with_root_yaw(rotations[train][nearest], yaw_of(rotations[test, 0]))
    _place(inputs, features, train, test, q_est, {"oracle_train_frames": train[nearest], "oracle_angle_deg": angle_deg})
    return {"train_frames": len(train), "test_frames": len(test), "mean_oracle_angle_deg": float(angle_deg.mean())}


def _fit_cnn2(inputs: StageInputs) -> dict[str, Any]:
    from mvvbench.models.data import HistogramSet
    from mvvbench.models.train import fit_cnn2, load_model, save_model

    config = inputs.config
    features = load_features(inputs.paths["features"])
    train, _ = split_frames(features, config, str(inputs.paths["features"]))
    data = HistogramSet.from_features(features, source=str(inputs.paths["features"])).subset(train)
    init_from = load_model(inputs.paths["cnn1"] / "model.ckpt") if "cnn1" in inputs.paths else None
    model = fit_cnn2(data, None, fit_sections(config), checkpoint_dir=inputs.work.checkpoint_dir, logger=inputs.logger, init_from=init_from)
    save_model(model, inputs.work.out_dir / "model.ckpt")
    write_training_summary(inputs.work.out_dir, model)
    return {"train_frames": len(data)}


def _regress(inputs: StageInputs) -> dict[str, Any]:
    from mvvbench.models.inference import predict_positions
    from mvvbench.models.train import load_model

    features = load_features(inputs.paths["features"])
    _, test = split_frames(features, inputs.config, str(inputs.paths["features"]))
    model = load_model(inputs.paths["cnn2"] / "model.ckpt")
    positions = predict_positions(
        model, features.histograms[test], centroids=np.asarray(features.centroids)[test], progress=inputs.config["progress"]
    )
    np.savez(inputs.work.out_dir / "estimate.npz", frames=test, positions_est=positions.astype(np.float64))
    return {"test_frames": len(test)}


def _fit_vox(inputs: StageInputs) -> dict[str, Any]:
    """VOX trained on the training frames' occupancy cubes, targets their joints relative to the centroid."""
    from mvvbench.models.vox_training import fit_vox, save_vox

    config = inputs.config
    features = load_features(inputs.paths["features"])
    train, _ = split_frames(features, config, str(inputs.paths["features"]))
    centroids = np.asarray(features.centroids, dtype=np.float64)[train]
    train = train[np.all(np.isfinite(centroids), axis=1)]  # a frame with no hull has no cube to learn from
    targets = np.asarray(features.joint_positions, dtype=np.float64)[train] - np.asarray(features.centroids, dtype=np.float64)[train, None]
    model = fit_vox(
        np.asarray(features.histograms[train]),
        targets,
        fit_sections(config),
        half_side_m=float(config["half_side_m"]),
        checkpoint_dir=inputs.work.checkpoint_dir,
        train_rotations=np.asarray(features.local_rotations, dtype=np.float64)[train],
        logger=inputs.logger,
    )
    save_vox(model, inputs.work.out_dir / "model.ckpt")
    write_training_summary(inputs.work.out_dir, model)
    return {"train_frames": len(train)}


def _vox_pose(inputs: StageInputs) -> dict[str, Any]:
    """VOX's joint positions of the test frames (world metres), and their local rotations: the
    rotation head's, else retargeted from the positions onto each frame's bone offsets with the
    mean training pose giving the twists positions cannot fix."""
    from mvvbench.embeddings.floors import mean_pose
    from mvvbench.models.vox import positions_to_rotations
    from mvvbench.models.vox_training import load_vox, predict_vox

    features = load_features(inputs.paths["features"])
    train, test = split_frames(features, inputs.config, str(inputs.paths["features"]))
    model = load_vox(inputs.paths["vox"] / "model.ckpt")
    centroids = np.asarray(features.centroids, dtype=np.float64)[test]
    positions, rotations = predict_vox(
        model, np.asarray(features.histograms[test]), centroids=centroids, progress=inputs.config["progress"]
    )
    if rotations is None:
        reference = mean_pose(np.asarray(features.local_rotations, dtype=np.float64)[train])
        rotations = positions_to_rotations(positions, np.asarray(features.bone_offsets, dtype=np.float64)[test], reference_wxyz=reference)
    np.savez(inputs.work.out_dir / "estimate.npz", frames=test, q_est=rotations, positions_est=positions)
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
    metrics = pose_error_summary(p_true, p_est, q_true, q_est)
    if "variance" in estimate.files:
        metrics["mean_predictive_variance"] = float(np.mean(estimate["variance"]))
    out = inputs.work.out_dir
    write_metrics(out, metrics)
    artifacts = out / ARTIFACTS_DIR
    artifacts.mkdir()
    frame_index = np.asarray(features.frame_index)[frames]
    position = per_frame_position_error_mm(p_true, p_est)
    angle = per_frame_angle_error_deg(q_true, q_est) if has_angles else None
    with open(artifacts / "per_frame_errors.csv", "w") as stream:
        stream.write("frame_index,angle_error_deg,position_error_mm\n")
        for i, frame in enumerate(frame_index):
            angle_text = "" if angle is None else f"{angle[i]:.6f}"
            stream.write(f"{int(frame)},{angle_text},{position[i]:.6f}\n")
    per_frame_errors_png(frame_index, position, angle, artifacts / "per_frame_errors.png", title=inputs.config["title"])
    np.savez(
        artifacts / "predictions.npz",
        frame_index=frame_index.astype(np.int64),
        positions_est=p_est.astype(np.float64),
        positions_true=p_true,
    )


def _held_out_sequences(cfg: DictConfig, names: list[str], fold: str | None = None) -> tuple[str, list[str]]:
    """(fold, the Ballet sequences it tests on): ``fold`` (default ``experiment.fold``) ``paper`` (the
    last ``experiment.ballet_test_sequences`` names, sorted; or, where a dataset's standard protocol
    names its test takes, ``experiment.estimation_test_sequences`` or the takes of
    ``experiment.estimation_test_subjects`` (captures named ``<subject>_<sequence>``), sorted) or a
    fold of ``experiment.ballet_folds``."""
    from mvvbench.models.data import held_out_names

    fold = str(cfg.experiment.fold) if fold is None else fold
    listed = cfg.experiment.get("estimation_test_sequences")
    subjects = cfg.experiment.get("estimation_test_subjects")
    if fold == "paper" and (listed or subjects):
        if listed:
            listed = sorted(map(str, listed))
            missing = [n for n in listed if n not in names]
            if missing:
                raise ValueError(f"experiment.estimation_test_sequences: {missing} are not among the captures {sorted(names)}")
        else:
            prefixes = tuple(f"{str(s).lower()}_" for s in subjects)
            listed = sorted(n for n in names if n.lower().startswith(prefixes))
            if not listed:
                raise ValueError(f"experiment.estimation_test_subjects: no capture of {list(subjects)} among {sorted(names)}")
        if len(listed) >= len(set(names)):
            raise ValueError(f"the standard protocol's test takes are every capture {sorted(names)}: none is left to train on")
        return fold, listed
    folds = int(cfg.experiment.ballet_folds)
    return fold, held_out_names(names, fold, folds, int(cfg.experiment.ballet_test_sequences))


def _facing_config(cfg: DictConfig, split: dict[str, Any]) -> dict[str, Any]:
    yaw = cfg.table2
    config = {**split, "neighbours": int(yaw.yaw_neighbours), "latitude_bands": yaw.yaw_latitude_bands}
    if config["latitude_bands"] is not None:
        config["latitude_bands"] = int(config["latitude_bands"])
    if str(yaw.yaw_reference) == "descriptor":
        config["candidates"] = int(yaw.yaw_candidates)
    return config


def build_cell(cfg: DictConfig, cache: StageCache) -> Cell:
    """The Table 2 cell of ``table2_method`` (the row ``cfg.table2`` declares, and the embedding it
    composes), ``model.fc``, ``representation.dynthresh.enabled`` and ``experiment.fold``."""
    method = table2_method(cfg.table2)
    composed = cfg.get("embedding")  # conf/embedding/<name>.yaml or the row's own node (docs/extending.md)
    embedding_name = None if composed is None else composed.get("method")
    if method.uses_cnn1 and (embedding_name is None or composed.get(embedding_name) is None):
        raise MethodDeclarationError(
            f"table2.method={method.name} is an embedding but composes no estimator: its config must set "
            f"embedding.method and embedding.<method> (with _target_); got embedding={embedding_name}"
        )
    if not method.uses_cnn1 and embedding_name is not None:
        raise MethodDeclarationError(
            f"table2.method={method.name} ({method.kind}) composes the embedding {embedding_name}; choose the row "
            "with table2_method=NAME rather than table2.method"
        )
    yaw, reference, root = str(cfg.table2.yaw), str(cfg.table2.yaw_reference), str(cfg.table2.root)
    representation = container(cfg.representation)
    if representation["kind"] != method.representation_kind:
        raise ValueError(
            f"table2.method={method.name} ({method.kind}) reads representation kind {method.representation_kind!r}, got"
            f" {representation['kind']!r} (representation={representation.get('name')})"
        )
    data_dir = Path(cfg.data_dir)
    ballet = capture_datasets(data_dir / cfg.experiment.estimation_captures)
    ballet_features = dataset_features(cfg, ballet, cache.root)
    names = sorted(d.path.stem for d in ballet)
    fold, test_names = _held_out_sequences(cfg, names)
    paper_split = sorted(test_names) == sorted(_held_out_sequences(cfg, names, "paper")[1])
    split = {"test_sequences": test_names, "train_stride": int(cfg.experiment.ballet_train_stride)}
    display = {"progress": bool(cfg.experiment.progress)}
    fc = int(cfg.model.fc)
    datasets: list[tuple[Any, str]] = []
    placement = {**split, "root": root, "yaw": yaw}
    if method.kind == "regression":
        cnn2_config = {**split, "fit": training_config(cfg, "regression_model")}
        cnn2_inputs: dict[str, Any] = {"features": ballet_features}
        if cfg.regression_model.init_from_cnn1:  # the paper's fine-tuning: CNN2's trunk starts from ROM's CNN1
            (rom,) = capture_datasets(data_dir / cfg.experiment.classification_capture)
            datasets.append((rom, "train (CNN1)"))
            cnn2_inputs["cnn1"] = cnn1_stage(cfg, dataset_features(cfg, [rom], cache.root), rom_held_out(cfg, rom, "paper"))
        cnn2 = Stage("cnn2", "2", cnn2_config, cnn2_inputs, _fit_cnn2, trains=True, display=training_display(cfg))
        estimate = Stage("cnn2_positions", "1", split, {"cnn2": cnn2, "features": ballet_features}, _regress, display=display)
    elif method.kind == "oracle":
        estimate = Stage("oracle_pose", "1", {**split, "root": root}, {"features": ballet_features}, _oracle_pose)
    elif method.kind == "volumetric":
        # One training per fold and threshold: model.fc is not in its key, so both FC columns share it.
        from mvvbench.models.vox_training import TRAIN_SETTINGS

        vox_fit = {"vox": container(cfg.vox), "train": {key: container(cfg.train)[key] for key in TRAIN_SETTINGS}}
        vox_config = {**split, "fit": vox_fit, "half_side_m": float(representation["histogram"]["r_max_m"])}
        vox = Stage("vox", "1", vox_config, {"features": ballet_features}, _fit_vox, trains=True, display=training_display(cfg))
        estimate = Stage("vox_pose", "1", split, {"vox": vox, "features": ballet_features}, _vox_pose, display=display)
    else:
        inputs: dict[str, Stage] = {"features": ballet_features}
        descriptors = None
        if method.uses_cnn1:
            (rom,) = capture_datasets(data_dir / cfg.experiment.classification_capture)
            datasets.append((rom, "train (CNN1)"))
            # The ROM split of the paper whatever the Ballet fold: one CNN1 per FC width and threshold.
            cnn1 = cnn1_stage(cfg, dataset_features(cfg, [rom], cache.root), rom_held_out(cfg, rom, "paper"))
            descriptors = descriptors_stage(cfg, cnn1, ballet_features)
            inputs["descriptors"] = descriptors
        if yaw == "histogram_shift":
            if reference == "descriptor" and descriptors is None:
                raise ValueError(f"table2.yaw_reference=descriptor needs CNN1 descriptors, which {method.name} has none of")
            facing_inputs = {"features": ballet_features}
            if reference == "descriptor":
                facing_inputs["descriptors"] = descriptors
            inputs["facing"] = Stage("facing", "1", _facing_config(cfg, split), facing_inputs, _facing)
        if method.kind == "floor":
            estimate = Stage("mean_pose", "1", placement, inputs, _mean_pose)
        else:
            embedding = {"method": embedding_name, embedding_name: container(composed[embedding_name])}
            # GP and GP-LVM fit with torch: their figures depend on the thread count as CNN1's do.
            config = {**placement, "embedding": embedding, "threads": int(cfg.train.threads)}
            estimate = Stage("embedding", "2", config, inputs, _embed)
    dynthresh = bool(representation["dynthresh"]["enabled"])
    row = method.name
    title = f"{row}, FC {fc}, dynamic threshold {'on' if dynthresh else 'off'}"
    evaluate = Stage("table2_evaluate", "1", {"title": title}, {"estimate": estimate, "features": ballet_features}, _evaluate)
    datasets += [(d, "test" if d.path.stem in test_names else "train") for d in ballet]
    test_capture = next(d.path for d in ballet if d.path.stem == test_names[-1])
    params = {**method.params(), "fc": fc, "dynthresh": dynthresh, "fold": fold, "paper_split": paper_split}
    # tracking.log_models: log + register the estimator
    from mvvbench.experiments.estimator_logging import TAG_REGISTRATION, estimator_logging, registration_note

    final = estimator_logging(cfg, evaluate, method, paper_split=paper_split)
    tags = {TAG_REGISTRATION: registration_note(cfg, method, paper_split=paper_split, fold=str(fold))}
    return Cell("table2", row, params, final, tuple(datasets), test_capture, tags)
