"""RBF support vector machines on CNN1 descriptors or DFT histograms (Table 1's SVM rows).

Inputs of any trailing shape are flattened ((N, 5, R, C) DFT histograms become (N, 5 R C)),
centred and scaled (``scaling``), and classified one-vs-rest: one binary RBF SVC per class
trained on the same kernel, whose signed margins are the columns of ``decision_function``, the
per-class rankings ``mean_average_precision`` expects. (libsvm's multi-class SVC is one-vs-one;
its ``decision_function_shape="ovr"`` scores are vote counts plus a confidence squashed under
1/3, so they rank a class's frames by votes first, not by that class's margin.)

The RBF kernel ``exp(-gamma |x - y|^2)`` is computed here with BLAS matrix products and handed
to libsvm precomputed: libsvm's own dense kernel loop is unvectorised, and on 10^4-dimensional
histograms it spent minutes where a matrix product takes a fraction of a second. The products
run in float64 (on float32 inputs, blocks at a time), so a row's scores do not depend on the
batch it arrives in: float32 products round differently with the batch size.

C and gamma: with ``groups`` (the training frames' performers) and a grid of more than one
point, ``fit`` picks the pair with the best mean MAP over ``GroupKFold`` folds of the training
frames, then refits on all of them. The scaling and the gamma heuristic do not look at labels;
they are fitted once on all training frames, so every fold and C slices one squared-distance
matrix and each gamma costs one ``exp``. The default ``scaling`` was chosen by inner-CV MAP on
development captures: ``docs/protocol.md``, "SVM: scaling, C and gamma" (numbers and script).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.model_selection import GroupKFold
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from sklearn.utils.validation import check_is_fitted

from mvvbench.evaluation import mean_average_precision

SCALINGS = ("per_feature", "global", "floored")
_BLOCK_BYTES = 1 << 27  # float64 rows of one block of the distance computation, at most 128 MiB


def squared_distances(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(M, N) float64 squared Euclidean distances between the rows of ``A`` (M, D) and ``B`` (N, D).

    Computed in float64 blocks (``|a|^2 + |b|^2 - 2 a.b``, clipped at 0), so memory stays
    near the inputs' own and entry (i, j) is the same, to float64 rounding, whatever the other rows.
    """
    if A.ndim != 2 or B.ndim != 2 or A.shape[1] != B.shape[1]:
        raise ValueError(f"expected (M, D) and (N, D) inputs, got {A.shape} and {B.shape}")
    rows = max(1, _BLOCK_BYTES // (8 * max(1, A.shape[1])))
    out = np.empty((A.shape[0], B.shape[0]))
    for i in range(0, A.shape[0], rows):
        a = A[i : i + rows].astype(np.float64)
        a_norms = np.einsum("ij,ij->i", a, a)
        for j in range(0, B.shape[0], rows):
            b = B[j : j + rows].astype(np.float64)
            block = a_norms[:, None] + np.einsum("ij,ij->i", b, b)[None, :] - 2.0 * (a @ b.T)
            out[i : i + rows, j : j + rows] = np.maximum(block, 0.0)
    return out


def _fit_one_vs_rest(kernel: np.ndarray, y: np.ndarray, C: float) -> tuple[np.ndarray, list[SVC]]:
    """(trained classes (K,), one binary SVC per class) on the (N, N) precomputed ``kernel``, ``y`` (N,) int."""
    classes = np.unique(y)
    if len(classes) < 2:
        raise ValueError(f"the SVM needs at least two classes in its training labels, got one class ({classes[0]})")
    return classes, [SVC(kernel="precomputed", C=C).fit(kernel, y == c) for c in classes]


def _one_vs_rest_scores(kernel: np.ndarray, classes: np.ndarray, svcs: list[SVC], num_classes: int) -> np.ndarray:
    """(M, num_classes) float64 margins from the (M, N) kernel against the training rows.

    An untrained class scores 1 below the lowest trained score of its row.
    """
    margins = np.stack([svc.decision_function(kernel) for svc in svcs], axis=1)
    scores = np.empty((kernel.shape[0], num_classes))
    scores[:] = (margins.min(axis=1) - 1.0)[:, None]
    scores[:, classes] = margins
    return scores


class SVMClassifier(ClassifierMixin, BaseEstimator):
    """Scaled inputs -> one-vs-rest RBF SVCs, scores for ``num_classes`` classes.

    Args:
        num_classes: the classes' count C; labels are indices in [0, C).
        C, gamma: the soft-margin C and the RBF gamma (a float, or ``"scale"``: scikit-learn's
            ``1 / (D * var)`` of the scaled training inputs); ``fit`` without ``groups`` uses them.
        C_grid: the C values the inner cross-validation compares (None: ``C`` alone).
        gamma_scale_grid: the factors of ``gamma`` it compares (None: 1 alone). A grid of one
            point is used as it is, without cross-validation.
        inner_folds: its ``GroupKFold`` folds (at most the number of groups).
        scaling: how centred features are divided: ``"per_feature"`` by their own standard deviation
            (``StandardScaler``), ``"global"`` all by one (the root mean variance, so their relative
            sizes stay), ``"floored"`` by ``sqrt(var + variance_floor * mean var)`` (per feature, but a
            near-empty bin is not blown up to the size of an informative one).
        variance_floor: the floor of ``"floored"``, a fraction of the mean per-feature variance.
        seed: the shuffle of groups into inner folds.

    Fitted attributes: ``classes_`` (C,) = 0..C-1 (the columns of ``decision_function``),
    ``mean_`` and ``scale_`` (D,) float32 (inputs become ``(x - mean_) / scale_``),
    ``train_scaled_`` (N, D) float32 scaled training inputs (the kernel's columns), ``C_`` and
    ``gamma_`` (those used), ``inner_cv_map_`` ((len C_grid, len gamma_scale_grid) float64 mean
    inner-fold MAP in [0, 1], None where nothing was selected), ``trained_classes_`` (K,) int and
    ``svcs_`` (K binary ``SVC``, one per class of the training labels), ``n_features_in_`` (D, after flattening).
    """

    def __init__(
        self,
        *,
        num_classes: int,
        C: float = 10.0,
        gamma: float | str = "scale",
        C_grid: Sequence[float] | None = None,
        gamma_scale_grid: Sequence[float] | None = None,
        inner_folds: int = 3,
        scaling: str = "floored",
        variance_floor: float = 0.3,
        seed: int = 0,
    ) -> None:
        self.num_classes = num_classes
        self.C = C
        self.gamma = gamma
        self.C_grid = C_grid
        self.gamma_scale_grid = gamma_scale_grid
        self.inner_folds = inner_folds
        self.scaling = scaling
        self.variance_floor = variance_floor
        self.seed = seed

    @staticmethod
    def _features(X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=np.float32)
        if X.ndim < 2 or X.shape[0] == 0:
            raise ValueError(f"expected (N, ...) inputs with N > 0, got {X.shape}: Reshape your data")
        X = X.reshape(X.shape[0], -1)
        if not np.isfinite(X).all():
            raise ValueError(f"inputs hold NaN or inf (first in row {int(np.argwhere(~np.isfinite(X))[0][0])})")
        return X

    def _check_params(self) -> tuple[list[float], list[float]]:
        """(C values, gamma factors) of the grid, after checking every parameter."""
        if self.num_classes < 2:
            raise ValueError(f"num_classes must be at least 2, got {self.num_classes}")
        if self.scaling not in SCALINGS:
            raise ValueError(f"scaling must be one of {SCALINGS}, got {self.scaling!r}")
        if not self.variance_floor >= 0:
            raise ValueError(f"variance_floor must be a number >= 0, got {self.variance_floor!r}")
        if self.inner_folds < 2:
            raise ValueError(f"inner_folds must be at least 2, got {self.inner_folds}")
        if not (self.gamma == "scale" or (isinstance(self.gamma, int | float) and self.gamma > 0)):
            raise ValueError(f"gamma must be 'scale' or a number > 0, got {self.gamma!r}")
        grids = {"C": [self.C], "C_grid": self.C_grid or [self.C], "gamma_scale_grid": self.gamma_scale_grid or [1.0]}
        for name, values in grids.items():
            if not all(value > 0 for value in values):
                raise ValueError(f"{name} must hold numbers > 0, got {values}")
        return [float(c) for c in grids["C_grid"]], [float(s) for s in grids["gamma_scale_grid"]]

    def fit(self, X: np.ndarray, y: np.ndarray, groups: np.ndarray | None = None) -> SVMClassifier:
        """Train on ``X`` (N, ...) float and ``y`` (N,) int class indices in [0, num_classes).

        ``groups`` (N,): each row's group (its performer); with it and a grid of more than one
        point, C and gamma are chosen by grouped inner cross-validation over these rows alone
        (with fewer than two groups there is nothing to cross-validate over: the configured values).
        """
        C_values, gamma_factors = self._check_params()
        X = self._features(X)
        y = np.asarray(y)
        if y.shape != (X.shape[0],) or not np.issubdtype(y.dtype, np.integer):
            raise ValueError(f"expected y as ({X.shape[0]},) int class indices, got {y.dtype} {y.shape}")
        if y.min() < 0 or y.max() >= self.num_classes:
            raise ValueError(f"class indices must lie in [0, {self.num_classes}), got [{y.min()}, {y.max()}]")
        if len(np.unique(y)) < 2:
            raise ValueError("the SVM needs at least two classes in its training labels, got one class")
        if groups is not None and np.shape(groups) != y.shape:
            raise ValueError(f"expected groups of shape {y.shape}, got {np.shape(groups)}")
        self.classes_ = np.arange(self.num_classes)
        self.n_features_in_ = X.shape[1]
        scaler = StandardScaler().fit(X)
        self.mean_ = scaler.mean_.astype(np.float32)
        if self.scaling == "per_feature":
            scale = scaler.scale_
        elif self.scaling == "global":
            scale = np.full(X.shape[1], np.sqrt(np.mean(scaler.var_)))
        else:
            scale = np.sqrt(scaler.var_ + self.variance_floor * np.mean(scaler.var_))
        self.scale_ = np.where(scale > 0, scale, 1.0).astype(np.float32)  # constant inputs stay 0
        self.train_scaled_ = (X - self.mean_) / self.scale_
        # The scaled inputs are centred per feature, so their variance over all entries is the mean per-feature variance.
        variance = float(np.mean(scaler.var_ / self.scale_.astype(np.float64) ** 2))
        gamma = (1.0 / (X.shape[1] * variance) if variance > 0 else 1.0) if self.gamma == "scale" else float(self.gamma)
        squared = squared_distances(self.train_scaled_, self.train_scaled_)
        self.C_, self.gamma_, self.inner_cv_map_ = float(self.C), gamma, None
        # Fewer than two groups (a smoke fold training on one performer): nothing to cross-validate over.
        grouped = groups is not None and len(np.unique(groups)) >= 2
        if grouped and len(C_values) * len(gamma_factors) > 1:
            self.inner_cv_map_ = self._inner_cv_map(squared, y, np.asarray(groups), gamma, C_values, gamma_factors)
            best_C, best_factor = np.unravel_index(np.argmax(self.inner_cv_map_), self.inner_cv_map_.shape)
            self.C_, self.gamma_ = C_values[best_C], gamma * gamma_factors[best_factor]
        elif grouped:
            self.C_, self.gamma_ = C_values[0], gamma * gamma_factors[0]
        self.trained_classes_, self.svcs_ = _fit_one_vs_rest(np.exp(-self.gamma_ * squared), y, self.C_)
        return self

    def _inner_cv_map(
        self, squared: np.ndarray, y: np.ndarray, groups: np.ndarray, gamma: float, C_values: list[float], gamma_factors: list[float]
    ) -> np.ndarray:
        """(len C_values, len gamma_factors) mean MAP over grouped folds of the (N, N) training ``squared`` distances."""
        names = np.unique(groups)
        folds = GroupKFold(n_splits=min(self.inner_folds, len(names)), shuffle=True, random_state=self.seed)
        splits = list(folds.split(squared, y, groups))
        maps = np.zeros((len(C_values), len(gamma_factors), len(splits)))
        for g, factor in enumerate(gamma_factors):
            kernel = np.exp(-gamma * factor * squared)
            for f, (fit_rows, held_rows) in enumerate(splits):
                fit_kernel, held_kernel = kernel[np.ix_(fit_rows, fit_rows)], kernel[np.ix_(held_rows, fit_rows)]
                for c, C in enumerate(C_values):
                    classes, svcs = _fit_one_vs_rest(fit_kernel, y[fit_rows], C)
                    scores = _one_vs_rest_scores(held_kernel, classes, svcs, self.num_classes)
                    maps[c, g, f] = mean_average_precision(y[held_rows], scores)
        return maps.mean(axis=2)

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        """(N, num_classes) float64 one-vs-rest margins, column c for class c, higher = more likely.

        Classes absent from training get a score below every other score of their row.
        """
        check_is_fitted(self)
        X = self._features(X)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"X has {X.shape[1]} features, but {type(self).__name__} is expecting {self.n_features_in_} features as input")
        kernel = np.exp(-self.gamma_ * squared_distances((X - self.mean_) / self.scale_, self.train_scaled_))
        return _one_vs_rest_scores(kernel, self.trained_classes_, self.svcs_, self.num_classes)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """(N,) int64 predicted class indices."""
        return np.argmax(self.decision_function(X), axis=1).astype(np.int64)
