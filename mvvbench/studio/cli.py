"""``mvvbench synth dataset=rom|ballet profile=smoke|quick|paper output=PATH``."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from mvvbench.studio.synthesise import synthesise


def main(cfg: DictConfig) -> list[Path]:
    """Hydra entry point: synthesise ``cfg.dataset`` into ``cfg.output`` and print the files written."""
    paths = synthesise(cfg, Path(cfg.output))
    for path in paths:
        print(path)
    return paths
