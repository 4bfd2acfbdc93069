"""Where mvvbench finds its configuration.

The Hydra config groups and the BVH joint maps ship inside the package (``mvvbench/conf``), so
an installed wheel works without a checkout; in a checkout the top-level ``conf/`` is a symlink
to the same folder. ``MVVBENCH_CONF`` points at another folder of the same layout instead (a
studio's own copy, edited without touching the install).

This module imports nothing heavy: the CLI reads it before deciding what to load.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

CONF_ENV_VAR = "MVVBENCH_CONF"


def conf_dir() -> Path:
    """The configuration folder: ``$MVVBENCH_CONF`` when set and non-empty, else the packaged one."""
    override = os.environ.get(CONF_ENV_VAR)
    if override:
        return Path(override).expanduser().resolve()
    # A regular (non-zip) install: the Traversable is a real directory Hydra can read.
    return Path(str(files("mvvbench") / "conf")).resolve()


CONF_DIR: Path = conf_dir()
