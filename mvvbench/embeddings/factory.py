"""Build an embedding or the SVM from its Hydra config node (``conf/embedding/*.yaml``, ``conf/classifier/svm.yaml``).

An embedding node names its ``method`` and holds that method's options under a key of the
same name (``{method: gp, gp: {variant: sparse, ...}}``); profiles resize those options.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from mvvbench.embeddings.base import PoseEmbedding
from mvvbench.embeddings.svm import SVMClassifier

EMBEDDING_METHODS: dict[str, str] = {
    "nn": "nearest training descriptor (eq. 10)",
    "ple": "geodesic-weighted K neighbours on a kNN graph (eq. 11)",
    "gp": "GP regression descriptors -> quaternions (eq. 15), exact or sparse",
    "gplvm": "Bayesian GP-LVM over the joint space C x Q (eq. 14)",
}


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


def make_embedding(cfg: Any) -> PoseEmbedding:
    """An unfitted embedding from ``cfg`` = ``{method: <nn|ple|gp|gplvm>, <method>: {options}}``."""
    node = _plain(cfg)
    method = node.get("method")
    if method not in EMBEDDING_METHODS:
        raise ValueError(f"unknown embedding method {method!r}; expected one of {sorted(EMBEDDING_METHODS)}")
    options = dict(node.get(method) or {})
    if method == "nn":
        from mvvbench.embeddings.nearest import NearestNeighbourEmbedding

        return NearestNeighbourEmbedding(**options)
    if method == "ple":
        from mvvbench.embeddings.piecewise_linear import PiecewiseLinearEmbedding

        return PiecewiseLinearEmbedding(**options)
    if method == "gp":
        from mvvbench.embeddings.gp_regression import GaussianProcessEmbedding

        return GaussianProcessEmbedding(**options)
    from mvvbench.embeddings.gplvm import GPLVMEmbedding

    return GPLVMEmbedding(**options)


def make_classifier(cfg: Any, *, num_classes: int) -> SVMClassifier:
    """An unfitted SVM from ``cfg`` = ``{name: svm, C: ..., gamma: ...}``."""
    node = _plain(cfg)
    name = node.pop("name", "svm")
    node.pop("description", None)
    if name != "svm":
        raise ValueError(f"make_classifier builds the SVM only, got classifier {name!r}")
    return SVMClassifier(num_classes=num_classes, **node)
