"""A known smooth descriptor -> pose mapping, for tests and benchmarks of the embeddings.

Like CNN1 descriptors of a performer, the descriptors lie on a low-dimensional manifold: a
hidden pose parameter z in [-1, 1]^L drives both the descriptor (a smooth nonlinear image of z
in D dimensions, plus a little noise) and the 21 joint rotations (smooth rotation vectors of z).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mvvbench.skeleton.joints import NUM_JOINTS


def smooth_pose_mapping(
    count: int,
    *,
    descriptor_dims: int = 64,
    latent_dims: int = 4,
    noise: float = 0.01,
    max_angle_rad: float = 1.0,
    seed: int = 0,
    mapping_seed: int = 1234,
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` pairs of the mapping fixed by ``mapping_seed``; ``seed`` draws the samples.

    Returns:
        descriptors (count, descriptor_dims) float32; poses (count, 21, 4) float64 unit wxyz,
        each joint rotated by at most ``max_angle_rad`` radians.
    """
    mapping = np.random.default_rng(mapping_seed)
    to_descriptor = mapping.normal(size=(latent_dims, descriptor_dims))
    to_rotation = mapping.normal(scale=0.6, size=(latent_dims, NUM_JOINTS * 3))
    samples = np.random.default_rng(seed)
    z = samples.uniform(-1.0, 1.0, size=(count, latent_dims))
    descriptors = np.tanh(z @ to_descriptor) + samples.normal(scale=noise, size=(count, descriptor_dims))
    rotation_vectors = max_angle_rad * np.sin(z @ to_rotation).reshape(-1, 3) / np.sqrt(3.0)
    poses = Rotation.from_rotvec(rotation_vectors).as_quat(scalar_first=True).reshape(count, NUM_JOINTS, 4)
    return descriptors.astype(np.float32), poses
