"""Table 1 (sec. 4.2): pose classification on ROM, split by performer.

Rows (``conf/table1_row/``): DFT+SVM (an SVM on DFT-magnitude histograms), CNN1+DA1 and
CNN1+DA2 (CNN1's softmax), CNN1+DA2+SVM (an SVM on CNN1's descriptors). Scores of the test
performers' frames give MAP (one-vs-rest AP averaged over classes), accuracy and the confusion
matrix; the CNN1 of CNN1+DA2 is trained once and shared with CNN1+DA2+SVM.
"""

from __future__ import annotations

import pickle
from pathlib import Path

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
    write_metrics,
)
from mvvbench.experiments.figures import confusion_matrix_png
from mvvbench.experiments.runner import ARTIFACTS_DIR, Cell
from mvvbench.experiments.stages import Stage, StageInputs

DESCRIPTORS = ("DFT", "CNN1")
CLASSIFIERS = ("SVM", "softmax")


def _split(features_path: Path, test_performers: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(train frames, test frames, pose_class of all frames): labelled frames, split by performer."""
    from mvvbench.models.data import HistogramSet, split_by_performer

    data = HistogramSet.from_features(load_features(features_path), source=str(features_path)).labelled()
    train, test = split_by_performer(data, test_performers)
    return train.frames, test.frames, np.asarray(data.pose_class)


def _svm_scores(inputs: StageInputs) -> dict[str, int]:
    from mvvbench.embeddings import make_classifier

    config = inputs.config
    train, test, classes = _split(inputs.paths["features"], config["test_performers"])
    if "descriptors" in inputs.paths:
        X = np.load(inputs.paths["descriptors"] / "descriptors.npy", mmap_mode="r")
    else:
        X = load_features(inputs.paths["features"]).histograms
    svm = make_classifier(config["svm"], num_classes=config["num_classes"])
    svm.fit(np.asarray(X[np.sort(train)]), classes[np.sort(train)])
    test = np.sort(test)
    _save_scores(inputs.work.out_dir, svm.decision_function(np.asarray(X[test])), classes[test], test)
    with open(inputs.work.out_dir / "model.pkl", "wb") as stream:
        pickle.dump(svm, stream)
    return {"train_frames": len(train), "test_frames": len(test)}


def _softmax_scores(inputs: StageInputs) -> dict[str, int]:
    from mvvbench.models.inference import predict_class_scores
    from mvvbench.models.train import load_model

    _, test, classes = _split(inputs.paths["features"], inputs.config["test_performers"])
    test = np.sort(test)
    model = load_model(inputs.paths["cnn1"] / "model.ckpt")
    histograms = load_features(inputs.paths["features"]).histograms
    scores = predict_class_scores(model, histograms[test], progress=inputs.config["progress"])
    _save_scores(inputs.work.out_dir, scores, classes[test], test)
    return {"test_frames": len(test)}


def _save_scores(out: Path, scores: np.ndarray, labels: np.ndarray, frames: np.ndarray) -> None:
    np.save(out / "scores.npy", np.asarray(scores, dtype=np.float64))
    np.save(out / "labels.npy", np.asarray(labels, dtype=np.int64))
    np.save(out / "frames.npy", np.asarray(frames, dtype=np.int64))


def class_names(capture_path: Path, num_classes: int) -> list[str]:
    """Pose names by class index, from the capture's labels (``class_<k>`` where a class is unseen)."""
    from mvvbench.capture.reader import open_capture

    with open_capture(capture_path) as capture:
        names = {label.pose_class: label.pose_name for label in capture.labels() if label.pose_class >= 0}
    return [names.get(k) or f"class_{k}" for k in range(num_classes)]


def _evaluate(inputs: StageInputs) -> None:
    from mvvbench.evaluation import accuracy, confusion_matrix, mean_average_precision

    scores = np.load(inputs.paths["scores"] / "scores.npy")
    labels = np.load(inputs.paths["scores"] / "labels.npy")
    predicted = np.argmax(scores, axis=1)
    num_classes = int(inputs.config["num_classes"])
    out = inputs.work.out_dir
    write_metrics(
        out,
        {"map_pct": 100.0 * mean_average_precision(labels, scores), "accuracy_pct": 100.0 * accuracy(labels, predicted)},
    )
    artifacts = out / ARTIFACTS_DIR
    artifacts.mkdir()
    matrix = confusion_matrix(labels, predicted, num_classes)
    names = class_names(inputs.paths["capture"], num_classes)
    header = ",".join(name.replace(",", " ") for name in names)
    np.savetxt(artifacts / "confusion_matrix.csv", matrix, fmt="%d", delimiter=",", header=header, comments="")
    confusion_matrix_png(matrix, names, artifacts / "confusion_matrix.png", title=inputs.config["title"])


def build_cell(cfg: DictConfig, cache: StageCache) -> Cell:
    """The Table 1 cell ``cfg.table1`` (row, descriptor, classifier) selects."""
    row = cfg.table1
    if row.descriptor not in DESCRIPTORS or row.classifier not in CLASSIFIERS:
        raise ValueError(f"table1: descriptor must be one of {DESCRIPTORS} and classifier one of {CLASSIFIERS}, "
                         f"got {row.descriptor!r} and {row.classifier!r}")  # fmt: skip
    if row.descriptor == "DFT" and row.classifier != "SVM":
        raise ValueError("table1: DFT histograms are classified by the SVM only (classifier=SVM)")
    (rom,) = capture_datasets("rom", Path(cfg.data_dir) / cfg.experiment.rom_capture)
    representation = container(cfg.representation)
    if representation["kind"] != ("dft" if row.descriptor == "DFT" else "spatial"):
        raise ValueError(f"table1 row {row.row}: descriptor {row.descriptor} needs representation kind "
                         f"{'dft' if row.descriptor == 'DFT' else 'spatial'}, got {representation['kind']!r}")  # fmt: skip
    features = dataset_features(cfg, [rom], cache.root)
    split = {"test_performers": int(cfg.experiment.rom_test_performers), "num_classes": int(cfg.model.num_classes)}
    display = {"progress": bool(cfg.experiment.progress)}
    svm = {k: v for k, v in container(cfg.classifier).items() if k != "description"}
    svm_config = {**split, "svm": svm}
    if row.descriptor == "DFT":
        scores = Stage("svm", "1", svm_config, {"features": features}, _svm_scores)
    else:
        cnn1 = cnn1_stage(cfg, features)
        if row.classifier == "softmax":
            scores = Stage("softmax_scores", "1", split, {"cnn1": cnn1, "features": features}, _softmax_scores,
                           display=display)  # fmt: skip
        else:
            descriptors = descriptors_stage(cfg, cnn1, features)
            scores = Stage("svm", "1", svm_config, {"features": features, "descriptors": descriptors}, _svm_scores)
    augment = "none" if row.descriptor == "DFT" else str(cfg.augment.name)
    fc = int(cfg.model.fc)
    title = row.row if row.descriptor == "DFT" else f"{row.row} (FC {fc})"
    evaluate = Stage("table1_evaluate", "1", {"num_classes": split["num_classes"], "title": title},
                     {"scores": scores, "capture": rom}, _evaluate)  # fmt: skip
    params = {"descriptor": row.descriptor, "augment": augment, "classifier": row.classifier, "fc": fc}
    return Cell("table1", str(row.row), params, evaluate, ((rom, "train+test, split by performer"),), rom.path)
