"""Classification scores for Table 1: mean average precision, accuracy, confusion matrix."""

from __future__ import annotations

import numpy as np
from sklearn.metrics import average_precision_score
from sklearn.metrics import confusion_matrix as _sklearn_confusion_matrix


def _labels(y: np.ndarray, name: str) -> np.ndarray:
    y = np.asarray(y)
    if y.ndim != 1 or not np.issubdtype(y.dtype, np.integer):
        raise ValueError(f"expected {name} as a 1-D integer array of class indices, got {y.dtype} {y.shape}")
    if y.size and y.min() < 0:
        raise ValueError(f"{name} holds a negative class index {int(y.min())}")
    return y


def mean_average_precision(y_true: np.ndarray, scores: np.ndarray) -> float:
    """Mean over classes of the one-vs-rest average precision, in [0, 1].

    Args:
        y_true: (N,) int class indices in [0, C).
        scores: (N, C) float, higher = more confident; column c scores class c.

    Returns:
        The mean of the per-class AP over the classes with at least one positive example in
        ``y_true`` (AP is undefined without positives). When every class occurs this equals
        ``sklearn.metrics.average_precision_score(one_hot(y_true), scores, average="macro")``.
    """
    y_true = _labels(y_true, "y_true")
    scores = np.asarray(scores, dtype=np.float64)
    if scores.ndim != 2 or scores.shape[0] != y_true.shape[0]:
        raise ValueError(f"expected scores of shape ({y_true.shape[0]}, C), got {scores.shape}")
    if y_true.size == 0:
        raise ValueError("mean_average_precision needs at least one example")
    if y_true.max() >= scores.shape[1]:
        raise ValueError(f"y_true holds class {int(y_true.max())} but scores have only {scores.shape[1]} columns")
    if not np.isfinite(scores).all():
        raise ValueError("scores hold NaN or inf")
    present = np.unique(y_true)
    precisions = [average_precision_score(y_true == c, scores[:, c]) for c in present]
    return float(np.mean(precisions))


def accuracy(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Fraction of ``y_pred`` (N,) int equal to ``y_true`` (N,) int, in [0, 1]."""
    y_true = _labels(y_true, "y_true")
    y_pred = _labels(y_pred, "y_pred")
    if y_true.shape != y_pred.shape or y_true.size == 0:
        raise ValueError(f"expected y_true and y_pred of one non-empty shape, got {y_true.shape} and {y_pred.shape}")
    return float(np.mean(y_true == y_pred))


def confusion_matrix(y_true: np.ndarray, y_pred: np.ndarray, num_classes: int) -> np.ndarray:
    """(C, C) int64 counts: rows the true class, columns the predicted class, C = ``num_classes``."""
    y_true = _labels(y_true, "y_true")
    y_pred = _labels(y_pred, "y_pred")
    if y_true.shape != y_pred.shape:
        raise ValueError(f"y_true {y_true.shape} and y_pred {y_pred.shape} differ in shape")
    for name, y in (("y_true", y_true), ("y_pred", y_pred)):
        if y.size and y.max() >= num_classes:
            raise ValueError(f"{name} holds class {int(y.max())}, outside [0, {num_classes})")
    return _sklearn_confusion_matrix(y_true, y_pred, labels=np.arange(num_classes)).astype(np.int64)


def mirror_twins(class_names: list[str]) -> np.ndarray:
    """(C,) int: each class's left/right mirror twin (``left_<pose>`` <-> ``right_<pose>``), itself if none."""
    index = {name: i for i, name in enumerate(class_names)}
    twins = np.arange(len(class_names))
    for i, name in enumerate(class_names):
        for side, other in (("left_", "right_"), ("right_", "left_")):
            if name.startswith(side) and other + name[len(side) :] in index:
                twins[i] = index[other + name[len(side) :]]
    return twins


def pair_merged_accuracy(y_true: np.ndarray, y_pred: np.ndarray, twins: np.ndarray) -> float:
    """Accuracy in [0, 1] that counts a prediction of the true class's mirror twin as correct.

    Args:
        y_true, y_pred: (N,) int class indices.
        twins: (C,) int, each class's twin (:func:`mirror_twins`).
    """
    y_true = _labels(y_true, "y_true")
    y_pred = _labels(y_pred, "y_pred")
    twins = np.asarray(twins)
    if y_true.shape != y_pred.shape or y_true.size == 0:
        raise ValueError(f"expected y_true and y_pred of one non-empty shape, got {y_true.shape} and {y_pred.shape}")
    return float(np.mean((y_pred == y_true) | (y_pred == twins[y_true])))
