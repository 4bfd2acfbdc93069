"""Shape checks shared by the metrics; each error names the argument and its shape."""

from __future__ import annotations

import numpy as np

MM_PER_M = 1000.0


def joint_arrays(est: np.ndarray, true: np.ndarray, width: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Both arrays as float64 of the same shape (..., J, width); raises ValueError otherwise."""
    est = np.asarray(est, dtype=np.float64)
    true = np.asarray(true, dtype=np.float64)
    for name, value in (("estimate", est), ("ground truth", true)):
        if value.ndim < 2 or value.shape[-1] != width:
            raise ValueError(f"expected {what} of shape (..., J, {width}), got {name} of shape {value.shape}")
    if est.shape != true.shape:
        raise ValueError(f"estimate {est.shape} and ground truth {true.shape} {what} differ in shape")
    if not (np.isfinite(est).all() and np.isfinite(true).all()):
        bad = "estimate" if not np.isfinite(est).all() else "ground truth"
        raise ValueError(f"{what}: the {bad} holds NaN or inf")
    return est, true
