"""Fixtures shared by the test modules."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from config_support import compose_config as _compose_config
from omegaconf import DictConfig


@pytest.fixture(scope="session")
def compose_config() -> Callable[..., DictConfig]:
    """``compose_config(config_name="run", overrides=[...], return_hydra_config=False) -> DictConfig``.

    The packaged Hydra config (``mvvbench.base.paths.CONF_DIR``) composed as the command of that name
    composes it; session-scoped, so module-scoped fixtures can use it too.
    """
    return _compose_config
