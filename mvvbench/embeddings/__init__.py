"""Descriptor -> pose embeddings (sec. 3.3) and the SVM classifier (sec. 4.2).

``make_embedding(cfg)`` builds NN, PLE, GP or GP-LVM from ``conf/embedding/*.yaml`` (the class its
``_target_`` names); every
embedding follows ``PoseEmbedding`` (``fit(descriptors (N, D), poses (N, 21, 4) wxyz)``,
``predict(descriptors) -> (M, 21, 4)``), the GP variants also ``ProbabilisticPoseEmbedding``
(``predict(descriptors, return_std=True)``; ``predicts_std`` tells them apart). Embeddings and the
SVM are scikit-learn estimators (``get_params``, ``set_params``, ``sklearn.base.clone``).
``joint_positions_from_rotations`` turns estimated rotations into joint positions.
Heavy modules (torch, gpytorch) load only when a GP embedding is built.
"""

from sklearn.exceptions import NotFittedError

from mvvbench.embeddings.base import PoseEmbedding, ProbabilisticPoseEmbedding, predicts_std
from mvvbench.embeddings.factory import class_scores, fit_classifier, make_classifier, make_embedding
from mvvbench.embeddings.nearest import DescriptorIndex, NearestNeighbourEmbedding
from mvvbench.embeddings.piecewise_linear import PiecewiseLinearEmbedding
from mvvbench.embeddings.positions import joint_positions_from_rotations, mean_root_offset
from mvvbench.embeddings.svm import SVMClassifier

__all__ = [
    "DescriptorIndex",
    "NearestNeighbourEmbedding",
    "NotFittedError",
    "PiecewiseLinearEmbedding",
    "PoseEmbedding",
    "ProbabilisticPoseEmbedding",
    "SVMClassifier",
    "class_scores",
    "fit_classifier",
    "joint_positions_from_rotations",
    "make_classifier",
    "make_embedding",
    "mean_root_offset",
    "predicts_std",
]
