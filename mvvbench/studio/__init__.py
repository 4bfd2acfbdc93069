"""The synthetic capture studio: performers, camera rigs, a blue screen, ROM and Ballet datasets.

``synthesise(cfg, output) -> list[Path]`` writes the composed ``synth`` config's dataset as
MCAP captures (``mvvbench synth dataset=rom|ballet profile=... output=PATH``).
"""

from __future__ import annotations

# Imported here, not lazily: the first import of the submodule would otherwise rebind the
# package's ``synthesise`` attribute to the module, shadowing a lazy wrapper of the same name.
from mvvbench.studio.synthesise import synthesise

__all__ = ["synthesise"]
