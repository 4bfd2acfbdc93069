"""The packaged Hydra configs composed as the commands compose them, for the tests.

Every composition goes through ``mvvbench.base.paths.CONF_DIR`` (the package's own config folder, or
``$MVVBENCH_CONF`` when it was set at import), never through a path rebuilt from the checkout.
``tests/conftest.py`` hands :func:`compose_config` to tests as the ``compose_config`` fixture;
module-level helpers that other test modules import call it directly.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

from omegaconf import DictConfig

from mvvbench.base.paths import CONF_DIR

REPO = Path(__file__).resolve().parents[1]


def compose_config(config_name: str = "run", overrides: Sequence[str] = (), *, return_hydra_config: bool = False) -> DictConfig:
    """``config_name`` (``run``, ``synth``, ``features``, ``import``, ...) composed with ``overrides``.

    ``return_hydra_config=True`` keeps the ``hydra`` node (the sweeper's axes, the launcher).
    Any Hydra state a previous test left behind is cleared first, so a test that ran a Hydra
    app in-process cannot make this one fail, and the composition leaves none behind.
    """
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    import mvvbench.experiments.runner  # noqa: F401  # its resolvers (${mvvbench.unique:}, .keys:, .values:), as `mvvbench run` has them

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name, overrides=list(overrides), return_hydra_config=return_hydra_config)


def smoke_workspace_overrides(root: Path, tracking_uri: str) -> list[str]:
    """The smoke profile on a workspace folder: its ``data/`` captures, ``cache/`` and ``tracking_uri``.

    10 cm voxels: the smoke captures' 8 x 4 x 2 m Ballet volume at 5 cm costs ~10 s per capture to set up.
    """
    return [
        "profile=smoke",
        "representation.voxel_size_m=0.1",
        "experiment.feature_workers=1",
        f"data_dir={root}/data",
        f"cache_dir={root}/cache",
        f"tracking_uri={tracking_uri}",
    ]


def cli_command(*arguments: str) -> list[str]:
    """``python -m mvvbench.cli ARGUMENTS`` on this interpreter."""
    return [sys.executable, "-m", "mvvbench.cli", *arguments]


def cli_environment() -> dict[str, str]:
    """The environment of a CLI subprocess: this checkout importable, no MLflow store or run inherited."""
    env = {k: v for k, v in os.environ.items() if k not in ("MLFLOW_TRACKING_URI", "MLFLOW_RUN_ID")}
    env["PYTHONPATH"] = str(REPO)
    return env
