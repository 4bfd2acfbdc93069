"""The synthetic capture studio: performers, camera rigs, a blue screen, ROM and Ballet datasets.

``synthesise(cfg, output) -> list[Path]`` writes the composed ``synth`` config's dataset as
MCAP captures (``mvvbench synth dataset=rom|ballet profile=... output=PATH``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from omegaconf import DictConfig


def synthesise(cfg: DictConfig, output: Path) -> list[Path]:
    """See :func:`mvvbench.studio.synthesise.synthesise`."""
    from mvvbench.studio.synthesise import synthesise as run

    return run(cfg, output)


__all__ = ["synthesise"]
