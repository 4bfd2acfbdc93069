"""Shape checks shared by the metrics; each error names the argument and its shape."""

from __future__ import annotations

import numpy as np

MM_PER_M = 1000.0


def joint_arrays(truth: np.ndarray, estimate: np.ndarray, width: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    """``(truth, estimate)`` as float64 of one shape (..., J, width); raises ValueError otherwise."""
    truth = np.asarray(truth, dtype=np.float64)
    estimate = np.asarray(estimate, dtype=np.float64)
    for name, value in (("estimate", estimate), ("ground truth", truth)):
        if value.ndim < 2 or value.shape[-1] != width:
            raise ValueError(f"expected {what} of shape (..., J, {width}), got {name} of shape {value.shape}")
    if estimate.shape != truth.shape:
        raise ValueError(f"estimate {estimate.shape} and ground truth {truth.shape} {what} differ in shape")
    if not (np.isfinite(estimate).all() and np.isfinite(truth).all()):
        bad = "estimate" if not np.isfinite(estimate).all() else "ground truth"
        raise ValueError(f"{what}: the {bad} holds NaN or inf")
    return truth, estimate
