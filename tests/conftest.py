"""Fixtures shared by the test modules."""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest
from config_support import cli_command, cli_environment, smoke_workspace_overrides
from config_support import compose_config as _compose_config
from omegaconf import DictConfig


@pytest.fixture(scope="session")
def compose_config() -> Callable[..., DictConfig]:
    """``compose_config(config_name="run", overrides=[...], return_hydra_config=False) -> DictConfig``.

    The packaged Hydra config (``mvvbench.base.paths.CONF_DIR``) composed as the command of that name
    composes it; session-scoped, so module-scoped fixtures can use it too.
    """
    return _compose_config


def tables_overrides(root: Path) -> list[str]:
    """The smoke profile on the tables workspace ``root``, tracked in ``sqlite:///<root>/mlflow.db``."""
    return smoke_workspace_overrides(root, f"sqlite:///{root}/mlflow.db")


def run_table_sweep(root: Path, table: str, name: str, *overrides: str) -> subprocess.CompletedProcess:
    """``mvvbench run -m experiment=TABLE [OVERRIDES]`` on ``root`` as a user runs it (a subprocess), into
    ``<root>/sweeps/NAME``; its stdout (the deep links it prints among it) is kept in ``<root>/sweeps/NAME.out``."""
    command = cli_command("run", "-m", f"experiment={table}", f"hydra.sweep.dir={root}/sweeps/{name}", *tables_overrides(root), *overrides)
    result = subprocess.run(command, cwd=root, env=cli_environment(), capture_output=True, text=True, timeout=900)
    (root / "sweeps").mkdir(parents=True, exist_ok=True)
    (root / "sweeps" / f"{name}.out").write_text(result.stdout)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
    return result


@pytest.fixture(scope="session")
def tables_workspace(tmp_path_factory, compose_config) -> Path:
    """Both tables end to end at the smoke profile, built once per session (a few minutes on 2 cores).

    The workspace folder: smoke ROM and Ballet captures under ``data/``, the stage store under
    ``cache/``, and ``mvvbench run -m experiment=table1`` then ``experiment=table2`` tracked in
    ``sqlite:///<root>/mlflow.db`` (run artifacts under ``<root>/mlruns``), each sweep's console
    output in ``sweeps/table1-first.out`` and ``sweeps/table2-first.out``. Tests that use it may add
    runs (a rerun adds parent runs), never remove any.
    """
    from mvvbench.experiments.main_job import synthesise_datasets

    root = tmp_path_factory.mktemp("tables")
    synthesise_datasets(compose_config("run", tables_overrides(root)), "smoke")
    for table in ("table1", "table2"):
        run_table_sweep(root, table, f"{table}-first")
    # VOX (beyond the paper) has its own sweep; here at both thresholds, as Table 2's rows are.
    run_table_sweep(root, "table2_vox", "table2_vox-first", "representation.dynthresh.enabled=false,true")
    return root
