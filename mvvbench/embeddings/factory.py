"""Build an embedding or the SVM from its Hydra config node (``conf/embedding/*.yaml``, ``conf/classifier/svm.yaml``).

An embedding node names its ``method`` and holds that method's estimator under a key of the same
name: ``{method: gp, gp: {_target_: mvvbench.embeddings.gp_regression.GaussianProcessEmbedding,
<its arguments>}}`` (``hydra.utils.instantiate`` builds the inner node alike); profiles resize the
arguments. The classifier node is ``{_target_: ..., <its arguments>}`` beside its labels. A
``_target_`` must name a scikit-learn estimator class.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sklearn.base import BaseEstimator

from mvvbench.embeddings.base import PoseEmbedding
from mvvbench.embeddings.svm import SVMClassifier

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


def make_classifier(cfg: Any, *, num_classes: int) -> SVMClassifier:
    """An unfitted classifier from ``cfg`` = ``{name, description, _target_: CLASS, <arguments>}``."""
    arguments = {key: value for key, value in _plain(cfg).items() if key not in _LABELS}
    cls = _estimator_class(arguments.pop("_target_", None), "classifier")
    return cls(num_classes=num_classes, **arguments)  # type: ignore[return-value]
