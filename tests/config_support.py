"""The packaged Hydra configs composed as the commands compose them, for the tests.

Every composition goes through ``mvvbench.base.paths.CONF_DIR`` (the package's own config folder, or
``$MVVBENCH_CONF`` when it was set at import), never through a path rebuilt from the checkout.
``tests/conftest.py`` hands :func:`compose_config` to tests as the ``compose_config`` fixture;
module-level helpers that other test modules import call it directly.
"""

from __future__ import annotations

from collections.abc import Sequence

from omegaconf import DictConfig

from mvvbench.base.paths import CONF_DIR


def compose_config(config_name: str = "run", overrides: Sequence[str] = (), *, return_hydra_config: bool = False) -> DictConfig:
    """``config_name`` (``run``, ``synth``, ``features``, ``import``, ...) composed with ``overrides``.

    ``return_hydra_config=True`` keeps the ``hydra`` node (the sweeper's axes, the launcher).
    Any Hydra state a previous test left behind is cleared first, so a test that ran a Hydra
    app in-process cannot make this one fail, and the composition leaves none behind.
    """
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name, overrides=list(overrides), return_hydra_config=return_hydra_config)
