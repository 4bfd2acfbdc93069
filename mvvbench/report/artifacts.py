"""Readers of the run artifacts docs/tracking.md names; a malformed file raises ``ReportError`` naming it."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mvvbench.report.errors import ReportError


@dataclass(frozen=True)
class ConfusionMatrix:
    """``counts`` (C, C) float64, rows true class, columns predicted; ``class_names`` (C,)."""

    class_names: tuple[str, ...]
    counts: np.ndarray

    def row_normalised(self) -> np.ndarray:
        """(C, C) float64, each row summing to 1 (a class never seen in the test set stays 0)."""
        totals = self.counts.sum(axis=1, keepdims=True)
        return np.divide(self.counts, totals, out=np.zeros_like(self.counts), where=totals > 0)


@dataclass(frozen=True)
class PerFrameErrors:
    """(T,) arrays: ``frame_index`` int64, ``angle_error_deg`` (NaN where not logged), ``position_error_mm``."""

    frame_index: np.ndarray
    angle_error_deg: np.ndarray
    position_error_mm: np.ndarray


@dataclass(frozen=True)
class Predictions:
    """``frame_index`` (T,) int64; ``positions_est``, ``positions_true`` (T, 21, 3) float64, world metres."""

    frame_index: np.ndarray
    positions_est: np.ndarray
    positions_true: np.ndarray


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_confusion_matrix(path: Path) -> ConfusionMatrix:
    """``confusion_matrix.csv``: a header of class names, then one row of counts per true class.

    A leading column of row labels (with or without a header cell of its own) is accepted.
    """
    with open(path, newline="") as f:
        rows = [row for row in csv.reader(f) if row]
    if len(rows) < 2:
        raise ReportError(f"{path}: expected a header of class names and one row per class, got {len(rows)} line(s)")
    header, body = rows[0], rows[1:]
    if not _is_number(body[0][0]):  # a row-label column
        body = [row[1:] for row in body]
        header = header[1:] if len(header) == len(body[0]) + 1 else header
    try:
        counts = np.array([[float(v) for v in row] for row in body], dtype=np.float64)
    except ValueError as error:
        raise ReportError(f"{path}: non-numeric count ({error})") from None
    if counts.ndim != 2 or counts.shape[0] != counts.shape[1] or counts.shape[1] != len(header):
        raise ReportError(f"{path}: expected a square matrix matching {len(header)} class names, got {counts.shape}")
    if (counts < 0).any():
        raise ReportError(f"{path}: negative counts")
    return ConfusionMatrix(tuple(header), counts)


def read_per_frame_errors(path: Path) -> PerFrameErrors:
    """``per_frame_errors.csv`` with columns ``frame_index,angle_error_deg,position_error_mm``."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        expected = {"frame_index", "angle_error_deg", "position_error_mm"}
        if reader.fieldnames is None or not expected <= set(reader.fieldnames):
            raise ReportError(f"{path}: expected columns {sorted(expected)}, got {reader.fieldnames}")
        rows = list(reader)
    try:
        frames = np.array([int(r["frame_index"]) for r in rows], dtype=np.int64)
        angle = np.array([float(r["angle_error_deg"]) if r["angle_error_deg"] else math.nan for r in rows])
        position = np.array([float(r["position_error_mm"]) for r in rows])
    except ValueError as error:
        raise ReportError(f"{path}: bad value ({error})") from None
    return PerFrameErrors(frames, angle, position)


def read_predictions(path: Path) -> Predictions:
    """``predictions.npz`` with ``frame_index`` (T,), ``positions_est`` and ``positions_true`` (T, 21, 3) metres."""
    with np.load(path) as data:
        missing = {"frame_index", "positions_est", "positions_true"} - set(data.files)
        if missing:
            raise ReportError(f"{path}: missing arrays {sorted(missing)}")
        frames = np.asarray(data["frame_index"], dtype=np.int64).reshape(-1)
        est = np.asarray(data["positions_est"], dtype=np.float64)
        true = np.asarray(data["positions_true"], dtype=np.float64)
    if est.shape != true.shape or est.shape[1:] != (21, 3) or est.shape[0] != frames.shape[0]:
        raise ReportError(f"{path}: expected positions (T, 21, 3) for T={frames.shape[0]} frames, got {est.shape} and {true.shape}")
    return Predictions(frames, est, true)
