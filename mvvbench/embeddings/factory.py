"""Build an embedding or a classifier from its Hydra config node (``conf/embedding/*.yaml``, ``conf/classifier/svm.yaml``).

An embedding node names its ``method`` and holds that method's estimator under a key of the same
name: ``{method: gp, gp: {_target_: mvvbench.embeddings.gp_regression.GaussianProcessEmbedding,
<its arguments>}}`` (``hydra.utils.instantiate`` builds the inner node alike); profiles resize the
arguments. The classifier node is ``{_target_: ..., <its arguments>}`` beside its labels. A
``_target_`` must name a scikit-learn estimator class.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator

from mvvbench.embeddings.base import PoseEmbedding

_LABELS = ("name", "description")


def _plain(node: Any) -> dict[str, Any]:
    """A mutable dict from a DictConfig or mapping (OmegaConf resolved if present)."""
    try:
        from omegaconf import DictConfig, OmegaConf

        if isinstance(node, DictConfig):
            return OmegaConf.to_container(node, resolve=True)  # type: ignore[return-value]
    except ImportError:  # omegaconf comes with hydra-core; plain dicts work without it
        pass
    if not isinstance(node, Mapping):
        raise TypeError(f"expected a config mapping, got {type(node).__name__}")
    return dict(node)


def _estimator_class(target: Any, where: str) -> type[BaseEstimator]:
    """The class ``target`` (a dotted path) names; a ``ValueError`` naming ``where`` unless it is an estimator class."""
    from hydra.utils import get_object

    if not isinstance(target, str) or not target:
        raise ValueError(f"{where}: _target_ must be a dotted class path, got {target!r}")
    try:
        cls = get_object(target)
    except Exception as error:  # noqa: BLE001 - Hydra wraps import errors in several types
        raise ValueError(f"{where}: _target_ {target!r} names nothing importable ({error})") from error
    if not (isinstance(cls, type) and issubclass(cls, BaseEstimator)):
        raise ValueError(f"{where}: _target_ {target!r} is not a scikit-learn estimator class")
    return cls


def make_embedding(cfg: Any) -> PoseEmbedding:
    """An unfitted embedding from ``cfg`` = ``{method: NAME, NAME: {_target_: CLASS, <arguments>}}``."""
    node = _plain(cfg)
    method = node.get("method")
    options = node.get(method) if isinstance(method, str) else None
    if not isinstance(options, Mapping):
        raise ValueError(f"embedding method {method!r} has no options node {method!r} in its config")
    arguments = dict(options)
    cls = _estimator_class(arguments.pop("_target_", None), f"embedding.{method}")
    return cls(**arguments)  # type: ignore[return-value]


def make_classifier(cfg: Any, *, num_classes: int) -> BaseEstimator:
    """An unfitted classifier from ``cfg`` = ``{name, description, _target_: CLASS, <arguments>}``: any
    scikit-learn classifier; ``num_classes`` is passed to a class that takes it (the SVM)."""
    arguments = {key: value for key, value in _plain(cfg).items() if key not in _LABELS}
    cls = _estimator_class(arguments.pop("_target_", None), "classifier")
    if "num_classes" in cls._get_param_names():
        arguments["num_classes"] = num_classes
    return cls(**arguments)


def fit_classifier(classifier: BaseEstimator, X: np.ndarray, y: np.ndarray, groups: np.ndarray) -> BaseEstimator:
    """``classifier.fit(X, y)``, with ``groups`` (each row's performer) where its ``fit`` takes them (the
    SVM's inner cross-validation over performers)."""
    if "groups" in inspect.signature(classifier.fit).parameters:
        return classifier.fit(X, y, groups=groups)
    return classifier.fit(X, y)


def class_scores(classifier: BaseEstimator, X: np.ndarray, num_classes: int) -> np.ndarray:
    """(N, num_classes) float64 per-class scores of a fitted classifier: ``decision_function`` where it
    has one (one-vs-rest decision values), else ``predict_proba``; a class it never saw in training
    scores below every other (a column of its lowest score minus one)."""
    raw = classifier.decision_function(X) if hasattr(classifier, "decision_function") else classifier.predict_proba(X)
    raw = np.asarray(raw, dtype=np.float64)
    classes = np.asarray(classifier.classes_)
    if raw.ndim == 1:  # a binary decision function scores the second class
        raw = np.stack([-raw, raw], axis=1)
    if raw.shape == (len(X), num_classes) and np.array_equal(classes, np.arange(num_classes)):
        return raw
    if raw.shape != (len(X), len(classes)) or classes.min() < 0 or classes.max() >= num_classes:
        raise ValueError(f"a classifier of classes {classes.tolist()} gave scores {raw.shape} for {num_classes} classes")
    scores = np.full((len(X), num_classes), (raw.min() if raw.size else 0.0) - 1.0)
    scores[:, classes.astype(np.int64)] = raw
    return scores
