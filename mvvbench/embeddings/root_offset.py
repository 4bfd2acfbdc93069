"""Where the hips lie relative to the volume centroid, as a function of the estimated pose.

An embedding estimates local rotations; its joint positions follow by forward kinematics
from a root placed at the visual hull's centroid mu plus an offset. The hull's centroid is
the body's centre of volume, so ``hips - mu`` depends on the pose (a raised leg or arm pulls
mu towards it) and turns with the performer's facing. ``PoseRootOffset`` fits that offset,
in the facing frame, as a ridge regression on the pose's joint positions relative to the
hips (forward kinematics of the facing-free rotations), from the training frames' ground
truth; at test time it reads the estimated pose and turns the offset to the estimate's yaw.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from mvvbench.embeddings.yaw import facing_free, yaw_of
from mvvbench.skeleton.joints import NUM_JOINTS
from mvvbench.skeleton.kinematics import forward_kinematics_per_frame


def _turned(vectors: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(F, 3) vectors turned by ``yaw`` (F,) radians about +Z."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * vectors[:, 0] - s * vectors[:, 1], s * vectors[:, 0] + c * vectors[:, 1], vectors[:, 2]], 1)


def _pose_features(rotations: np.ndarray, bone_offsets: np.ndarray) -> np.ndarray:
    """(F, 63) joint positions relative to the hips, facing frame, metres."""
    rotations = np.asarray(rotations, dtype=np.float64)
    if rotations.ndim != 3 or rotations.shape[1:] != (NUM_JOINTS, 4):
        raise ValueError(f"expected local rotations (F, {NUM_JOINTS}, 4) wxyz, got {rotations.shape}")
    offsets = np.asarray(bone_offsets, dtype=np.float64)
    if offsets.shape == (NUM_JOINTS, 3):
        offsets = np.broadcast_to(offsets, (len(rotations), NUM_JOINTS, 3))
    positions, _ = forward_kinematics_per_frame(offsets, facing_free(rotations), np.zeros((len(rotations), 3)))
    return positions.reshape(len(rotations), -1)


class PoseRootOffset(BaseEstimator):
    """Ridge regression of ``hips - centroid`` (facing frame) on the pose; see the module docstring.

    Args:
        alpha: ridge penalty on squared metres of joint position.

    Fitted attributes: ``ridge_``, the ``Ridge`` from (F, 63) hip-relative joint positions to the
    (F, 3) facing-frame offset; ``bone_offsets_``, the training frames' mean (21, 3) bone offsets,
    metres (what :meth:`predict` uses when it is given none).
    """

    def __init__(self, *, alpha: float = 0.1) -> None:
        self.alpha = alpha

    def fit(self, rotations: np.ndarray, bone_offsets: np.ndarray, hips: np.ndarray, centroids: np.ndarray) -> PoseRootOffset:
        """Fit on training frames: (N, 21, 4) wxyz true rotations, (N, 21, 3) or (21, 3) bone
        offsets, (N, 3) true hips and (N, 3) hull centroids, world metres.

        Raises:
            ValueError: ``alpha`` is not positive, there are no frames, the shapes disagree, or a
                hips or centroid value is not finite (an empty hull has no centroid).
        """
        from sklearn.linear_model import Ridge

        if not self.alpha > 0:
            raise ValueError(f"alpha must be positive, got {self.alpha}")
        rotations = np.asarray(rotations, dtype=np.float64)
        if len(rotations) == 0:
            raise ValueError("PoseRootOffset.fit needs at least one training frame, got none")
        hips, centroids = np.asarray(hips, dtype=np.float64), np.asarray(centroids, dtype=np.float64)
        if hips.shape != (len(rotations), 3) or centroids.shape != hips.shape:
            raise ValueError(f"expected hips and centroids ({len(rotations)}, 3), got {hips.shape}, {centroids.shape}")
        for name, values in (("hips", hips), ("centroids", centroids)):
            bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
            if bad.size:
                hint = " (an empty hull has no centroid: leave those frames out)" if name == "centroids" else ""
                raise ValueError(f"{name} of {bad.size} of {len(values)} frames are not finite, the first at frame {bad[0]}{hint}")
        features = _pose_features(rotations, bone_offsets)
        target = _turned(hips - centroids, -yaw_of(rotations[:, 0]))
        self.ridge_ = Ridge(alpha=self.alpha).fit(features, target)
        offsets = np.asarray(bone_offsets, dtype=np.float64)
        self.bone_offsets_ = offsets if offsets.ndim == 2 else offsets.mean(axis=0)
        return self

    def predict(self, rotations: np.ndarray, bone_offsets: np.ndarray | None = None) -> np.ndarray:
        """(F, 3) world offsets, metres, for estimated rotations (F, 21, 4) facing their root's yaw.

        ``bone_offsets``: (F, 21, 3) or (21, 3) metres; None: the training frames' mean
        (``bone_offsets_``). Before :meth:`fit`, raises scikit-learn's ``NotFittedError``.
        """
        check_is_fitted(self)
        rotations = np.asarray(rotations, dtype=np.float64)
        local = self.ridge_.predict(_pose_features(rotations, self.bone_offsets_ if bone_offsets is None else bone_offsets))
        return _turned(local, yaw_of(rotations[:, 0]))
