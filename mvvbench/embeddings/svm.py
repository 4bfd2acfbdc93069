"""RBF support vector machine on CNN1 descriptors or DFT histograms (Table 1's SVM rows).

Inputs of any trailing shape are flattened ((N, 5, R, C) DFT histograms become (N, 5 R C))
and standardised per feature before the RBF kernel. ``decision_function`` gives one
one-vs-rest score column per class, the input ``mean_average_precision`` expects.

The RBF kernel ``exp(-gamma |x - y|^2)`` is computed here with BLAS matrix products and handed
to libsvm precomputed: libsvm's own dense kernel loop is unvectorised, and on 10^4-dimensional
histograms it spent minutes where a matrix product takes a fraction of a second. The SVM is the
same (``gamma="scale"`` is scikit-learn's ``1 / (n_features * X.var())`` of the standardised
training inputs).
"""

from __future__ import annotations

import numpy as np
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from mvvbench.embeddings.base import require_fitted


class SVMClassifier:
    """Standardised inputs -> RBF SVC, scores for ``num_classes`` classes."""

    def __init__(self, *, num_classes: int, C: float = 10.0, gamma: float | str = "scale", seed: int = 0) -> None:
        if num_classes < 2:
            raise ValueError(f"num_classes must be at least 2, got {num_classes}")
        self.num_classes = num_classes
        self.C = C
        self.gamma = gamma
        self.seed = seed
        self._scaler: StandardScaler | None = None
        self._svc: SVC | None = None
        self._support: np.ndarray | None = None  # (N, D) float32 standardised training inputs
        self._gamma = 0.0

    @staticmethod
    def _features(X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=np.float32)
        if X.ndim < 2 or X.shape[0] == 0:
            raise ValueError(f"expected (N, ...) inputs with N > 0, got {X.shape}")
        X = X.reshape(X.shape[0], -1)
        if not np.isfinite(X).all():
            raise ValueError(f"inputs hold NaN or inf (first in row {int(np.argwhere(~np.isfinite(X))[0][0])})")
        return X

    def fit(self, X: np.ndarray, y: np.ndarray) -> SVMClassifier:
        """Train on ``X`` (N, ...) float and ``y`` (N,) int class indices in [0, num_classes)."""
        X = self._features(X)
        y = np.asarray(y)
        if y.shape != (X.shape[0],) or not np.issubdtype(y.dtype, np.integer):
            raise ValueError(f"expected y as ({X.shape[0]},) int class indices, got {y.dtype} {y.shape}")
        if y.min() < 0 or y.max() >= self.num_classes:
            raise ValueError(f"class indices must lie in [0, {self.num_classes}), got [{y.min()}, {y.max()}]")
        if len(np.unique(y)) < 2:
            raise ValueError("the SVM needs at least two classes in its training labels")
        self._scaler = StandardScaler().fit(X)
        self._support = self._scaler.transform(X).astype(np.float32)
        if self.gamma == "scale":
            variance = float(self._support.astype(np.float64).var())
            self._gamma = 1.0 / (X.shape[1] * variance) if variance > 0 else 1.0
        else:
            self._gamma = float(self.gamma)
        self._svc = SVC(kernel="precomputed", C=self.C, decision_function_shape="ovr", random_state=self.seed)
        self._svc.fit(self._kernel(self._support), y)
        self._feature_count = X.shape[1]
        return self

    def _kernel(self, Z: np.ndarray) -> np.ndarray:
        """(M, N) float64 RBF kernel between standardised (M, D) inputs and the training inputs."""
        support = self._support
        squared = (np.einsum("ij,ij->i", Z, Z)[:, None] + np.einsum("ij,ij->i", support, support)[None, :]
                   - 2.0 * (Z @ support.T)).astype(np.float64)  # fmt: skip
        return np.exp(-self._gamma * np.maximum(squared, 0.0))

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        """(N, num_classes) float64 scores, column c for class c, higher = more likely.

        Classes absent from training get a score below every other score of their row.
        """
        require_fitted(self._svc, self)
        X = self._features(X)
        if X.shape[1] != self._feature_count:
            raise ValueError(f"expected {self._feature_count} features per input, got {X.shape[1]}")
        raw = self._svc.decision_function(self._kernel(self._scaler.transform(X).astype(np.float32)))
        classes = self._svc.classes_
        if raw.ndim == 1:  # binary SVC: one signed margin for classes_[1]
            raw = np.stack([-raw, raw], axis=1)
        scores = np.empty((X.shape[0], self.num_classes))
        scores[:] = (raw.min(axis=1) - 1.0)[:, None]
        scores[:, classes] = raw
        return scores

    def predict(self, X: np.ndarray) -> np.ndarray:
        """(N,) int64 predicted class indices."""
        return np.argmax(self.decision_function(X), axis=1).astype(np.int64)
