"""``mvvbench run``: the Hydra task function, a thin shell around :func:`run_cell`."""

from __future__ import annotations

from omegaconf import DictConfig

from mvvbench.experiments.runner import run_cell
from mvvbench.experiments.tracking import raise_on_sigterm


def main(cfg: DictConfig) -> dict[str, float]:
    """Run (or reuse) the cell ``cfg`` selects; returns its final metrics."""
    raise_on_sigterm()
    result = run_cell(cfg)
    shown = ", ".join(f"{k}={v:.4g}" for k, v in sorted(result.metrics.items()))
    print(f"[mvvbench] run {result.run_id} ({'reused' if result.reused else 'new'}): {shown}")
    return dict(result.metrics)
