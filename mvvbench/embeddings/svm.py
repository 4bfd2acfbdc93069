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
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from sklearn.utils.validation import check_is_fitted


class SVMClassifier(ClassifierMixin, BaseEstimator):
    """Standardised inputs -> RBF SVC, scores for ``num_classes`` classes.

    Fitted attributes: ``classes_`` (C,) = 0..num_classes-1 (the columns of ``decision_function``),
    ``scaler_`` (the per-feature ``StandardScaler``), ``train_standardised_`` (N, D) float32
    standardised training inputs (the precomputed kernel's columns), ``gamma_`` (the RBF
    ``gamma`` used), ``svc_`` (the fitted ``SVC``), ``n_features_in_`` (D, after flattening).
    """

    def __init__(self, *, num_classes: int, C: float = 10.0, gamma: float | str = "scale", seed: int = 0) -> None:
        self.num_classes = num_classes
        self.C = C
        self.gamma = gamma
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

    def fit(self, X: np.ndarray, y: np.ndarray) -> SVMClassifier:
        """Train on ``X`` (N, ...) float and ``y`` (N,) int class indices in [0, num_classes)."""
        if self.num_classes < 2:
            raise ValueError(f"num_classes must be at least 2, got {self.num_classes}")
        X = self._features(X)
        y = np.asarray(y)
        if y.shape != (X.shape[0],) or not np.issubdtype(y.dtype, np.integer):
            raise ValueError(f"expected y as ({X.shape[0]},) int class indices, got {y.dtype} {y.shape}")
        if y.min() < 0 or y.max() >= self.num_classes:
            raise ValueError(f"class indices must lie in [0, {self.num_classes}), got [{y.min()}, {y.max()}]")
        if len(np.unique(y)) < 2:
            raise ValueError("the SVM needs at least two classes in its training labels, got one class")
        self.classes_ = np.arange(self.num_classes)
        self.n_features_in_ = X.shape[1]
        self.scaler_ = StandardScaler().fit(X)
        self.train_standardised_ = self.scaler_.transform(X).astype(np.float32)
        if self.gamma == "scale":
            variance = float(self.train_standardised_.astype(np.float64).var())
            self.gamma_ = 1.0 / (X.shape[1] * variance) if variance > 0 else 1.0
        else:
            self.gamma_ = float(self.gamma)
        svc = SVC(kernel="precomputed", C=self.C, decision_function_shape="ovr", random_state=self.seed)
        self.svc_ = svc.fit(self._kernel(self.train_standardised_), y)
        return self

    def _kernel(self, Z: np.ndarray) -> np.ndarray:
        """(M, N) float64 RBF kernel between standardised (M, D) inputs and the training inputs."""
        train = self.train_standardised_
        squared = (np.einsum("ij,ij->i", Z, Z)[:, None] + np.einsum("ij,ij->i", train, train)[None, :] - 2.0 * (Z @ train.T)).astype(
            np.float64
        )
        return np.exp(-self.gamma_ * np.maximum(squared, 0.0))

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        """(N, num_classes) float64 scores, column c for class c, higher = more likely.

        Classes absent from training get a score below every other score of their row.
        """
        check_is_fitted(self)
        X = self._features(X)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"X has {X.shape[1]} features, but {type(self).__name__} is expecting {self.n_features_in_} features as input")
        raw = self.svc_.decision_function(self._kernel(self.scaler_.transform(X).astype(np.float32)))
        classes = self.svc_.classes_
        if raw.ndim == 1:  # binary SVC: one signed margin for classes_[1]
            raw = np.stack([-raw, raw], axis=1)
        scores = np.empty((X.shape[0], self.num_classes))
        scores[:] = (raw.min(axis=1) - 1.0)[:, None]
        scores[:, classes] = raw
        return scores

    def predict(self, X: np.ndarray) -> np.ndarray:
        """(N,) int64 predicted class indices."""
        return np.argmax(self.decision_function(X), axis=1).astype(np.int64)
