"""The packaged Hydra configs composed as the commands compose them, for the tests.

Every composition goes through ``mvvbench.base.paths.CONF_DIR`` (the package's own config folder, or
``$MVVBENCH_CONF`` when it was set at import), never through a path rebuilt from the checkout.
``tests/conftest.py`` hands :func:`compose_config` to tests as the ``compose_config`` fixture;
module-level helpers that other test modules import call it directly.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig, OmegaConf

from mvvbench.base.paths import CONF_DIR

if TYPE_CHECKING:
    from mvvbench.volume.config import RepresentationConfig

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


def representation(name: str = "spatial", overrides: Sequence[str] = ()) -> dict[str, Any]:
    """``conf/representation/NAME.yaml`` composed (its defaults list applied), nested as the YAML, plain Python.

    ``overrides`` are relative to the group: ``["histogram.bins=16", "decode.reduction=2"]``.
    """
    return copy.deepcopy(_representation(name, tuple(overrides)))


@functools.cache
def _representation(name: str, overrides: tuple[str, ...]) -> dict[str, Any]:
    cfg = compose_config(f"representation/{name}", [f"representation.{override}" for override in overrides])
    return OmegaConf.to_container(cfg.representation, resolve=True)


def representation_config(name: str = "spatial", overrides: Sequence[str] = (), **fields: Any) -> RepresentationConfig:
    """The ``RepresentationConfig`` of :func:`representation`, with ``fields`` (dataclass names: ``bins=16``) replaced."""
    from mvvbench.volume.config import RepresentationConfig

    return dataclasses.replace(RepresentationConfig.from_mapping(representation(name, overrides)), **fields)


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


def table2_declaration(row: str) -> dict[str, str]:
    """The params a Table 2 cell of the packaged row ``row`` (``NN``, ``REG+FT``, ...) logs to declare what it
    is (``mvvbench.base.methods``), read from its ``conf/table2_method/`` file over ``run.yaml``'s defaults."""
    import yaml

    from mvvbench.base.methods import table2_method

    defaults = yaml.safe_load((CONF_DIR / "run.yaml").read_text())["table2"]
    for path in sorted((CONF_DIR / "table2_method").glob("*.yaml")):
        node = yaml.safe_load(path.read_text())["table2"]
        if node["method"] == row:
            declared = table2_method({**defaults, **node}).params()
            return {key: ("true" if value else "false") if isinstance(value, bool) else str(value) for key, value in declared.items()}
    raise KeyError(f"no conf/table2_method/ file declares the row {row!r}")
