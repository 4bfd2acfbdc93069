"""The shared tracking server (mvvbench.tracking_server): PostgreSQL backend, proxied artifacts, basic auth.

One module-scoped server on a private PostgreSQL cluster in a temporary folder; against it, two
Table 1 smoke sweeps at once (two of its rows, the joblib launcher, 2 workers each, one stage cache), then what a
lab relies on: every cell FINISHED exactly once, its artifacts downloadable through the server,
and ``mvvbench report http://...`` drawing Table 1 from those runs' metrics. A second server runs
MLflow's ``basic-auth`` app with its one user, the admin.
"""

from __future__ import annotations

import csv
import io
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from config_support import REPO, cli_command, cli_environment, compose_config, smoke_workspace_overrides

from mvvbench import tracking_server
from mvvbench.base import tracking_store

pytestmark = pytest.mark.skipif(
    tracking_server.postgres_bin_dir() is None,
    reason="PostgreSQL's initdb not found: install Debian's postgresql package (.ci/run does) or set PG_BIN",
)

# Two of Table 1's rows, one that trains a network per seed and one that does not (each runs once).
SWEPT_ROWS = "dft_svm,cnn1_da2"
TABLE1_ROWS = {"DFT+SVM", "CNN1+DA2"}
SEEDS = ["0", "1"]  # the smoke profile's train_seeds (Table 1's CNN1 rows)
FOLDS = {"0", "1"}  # the smoke profile's rom_folds
ADMIN = ("admin", "a-test-password-of-this-module")


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _server_dir() -> Path:
    # As root the cluster runs as user postgres, which cannot enter pytest's root-only (0700) tmp
    # folders: this one is searchable by all (the cluster's own folder inside stays 0700).
    root = Path(tempfile.mkdtemp(prefix="mvvbench-tracking-"))
    root.chmod(0o755)
    return root


@pytest.fixture(scope="module")
def server() -> Iterator[tracking_server.ServerInfo]:
    root = _server_dir()
    try:
        yield tracking_server.start(root, port=_free_port(), workers=2)
    finally:
        tracking_server.stop(root)
        shutil.rmtree(root, ignore_errors=True)


def _sweep(root: Path, url: str, name: str) -> subprocess.Popen:
    env = cli_environment()
    command = cli_command(
        "run",
        "-m",
        "experiment=table1",
        f"table1_row={SWEPT_ROWS}",
        *smoke_workspace_overrides(root, url),
        f"hydra.sweep.dir={root}/sweeps/{name}",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        "experiment.progress=false",
        "train.enable_progress_bar=false",
    )
    with open(root / f"{name}.log", "w") as log:
        return subprocess.Popen(command, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT)


@pytest.fixture(scope="module")
def swept(server: tracking_server.ServerInfo, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two Table 1 smoke sweeps run at once against the server; returns their workspace."""
    from mvvbench.studio import synthesise

    root = tmp_path_factory.mktemp("sweeps")
    synthesise(compose_config("synth", ["dataset=rom", "profile=smoke", f"output={root}/data/rom.mcap"]), root / "data" / "rom.mcap")
    sweeps = {name: _sweep(root, server.url, name) for name in ("first", "second")}
    try:
        for process in sweeps.values():
            process.wait(timeout=900)
    finally:
        for process in sweeps.values():
            process.kill()  # a no-op for a sweep that ended
    for name, process in sweeps.items():
        assert process.returncode == 0, f"sweep {name}:\n" + (root / f"{name}.log").read_text()[-4000:]
    return root


def _runs(url: str, role: str) -> list:
    client = tracking_store.client_for(url)
    experiment = client.get_experiment_by_name("mvvbench-table1")
    return client.search_runs([experiment.experiment_id], filter_string=f"tags.`mvvbench.role` = '{role}'")


def test_two_concurrent_sweeps_leave_every_cell_finished_exactly_once(server, swept):
    cells = _runs(server.url, "cell")
    seeds = {row: (SEEDS if row.startswith("CNN1") else [None]) for row in TABLE1_ROWS}
    assert sorted(((c.data.tags["mvvbench.row"], c.data.params["fold"], c.data.params.get("seed")) for c in cells), key=str) == sorted(
        ((row, fold, seed) for row in TABLE1_ROWS for fold in FOLDS for seed in seeds[row]), key=str
    ), "one run per cell: the sweep that came second reused the other's runs"
    assert {c.info.status for c in cells} == {"FINISHED"}
    assert len({c.data.tags["mvvbench.cell_digest"] for c in cells}) == len(cells)
    parents = _runs(server.url, "sweep")
    assert len(parents) == 2 and {p.info.status for p in parents} == {"FINISHED"}
    assert sum(p.data.metrics["sweep/cells_computed"] for p in parents) == len(cells)
    # Each sweep has rows x folds x seeds jobs; a row without a network runs once, its other seeds reuse it.
    jobs = len(TABLE1_ROWS) * len(FOLDS) * len(SEEDS)
    assert all(p.data.metrics["sweep/cells_computed"] + p.data.metrics["sweep/cells_reused"] == jobs for p in parents)
    assert all(p.data.metrics["sweep/cells_failed"] == 0 for p in parents)


def test_cell_artifacts_download_through_the_server_from_its_own_artifact_root(server, swept):
    import mlflow.artifacts

    for cell in _runs(server.url, "cell"):
        assert cell.info.artifact_uri.startswith("mlflow-artifacts:"), "artifacts go through the server's proxy"
        path = mlflow.artifacts.download_artifacts(
            run_id=cell.info.run_id,
            artifact_path="confusion_matrix.csv",
            dst_path=str(swept / "downloads" / cell.info.run_id),
            tracking_uri=server.url,
        )
        counts = np.array(list(csv.reader(io.StringIO(Path(path).read_text())))[1:], dtype=int)
        assert 100.0 * np.trace(counts) / counts.sum() == pytest.approx(cell.data.metrics["Table 1/accuracy_pct"])
        assert list(Path(server.artifacts).rglob(f"{cell.info.run_id}/artifacts/confusion_matrix.csv"))


def test_report_over_http_draws_table1_from_the_servers_runs(server, swept):
    out = swept / "report"
    result = subprocess.run(
        [sys.executable, "-m", "mvvbench.cli", "report", server.url, f"out_dir={out}", "progress=false"],
        check=False,
        cwd=swept,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-4000:]
    assert f"Tracking URI: {server.url}" in (out / "table1.md").read_text()
    cells = {c.info.run_id: c for c in _runs(server.url, "cell")}
    rows = [r for r in csv.DictReader(io.StringIO((out / "table1.csv").read_text())) if r["run_id"]]
    assert {r["row"].split(" ")[-1] for r in rows} == TABLE1_ROWS, "the rows swept, from the server's runs"
    for row in rows:
        folds = [cells[run_id] for run_id in row["run_id"].split()]
        seeds = SEEDS if row["row"].split(" ")[-1].startswith("CNN1") else ["0"]
        assert sorted(c.data.params["fold"] for c in folds) == sorted(f for f in FOLDS for _ in seeds), "every fold, once per seed"
        for metric in ("map_pct", "accuracy_pct"):  # each fold averages its seeds; with as many seeds in every fold, the plain mean
            assert float(row[metric]) == pytest.approx(np.mean([c.data.metrics[f"Table 1/{metric}"] for c in folds]))


@pytest.fixture(scope="module")
def auth_server() -> Iterator[tracking_server.ServerInfo]:
    root = _server_dir()
    try:
        with pytest.MonkeyPatch.context() as patch:
            patch.setenv("MLFLOW_AUTH_ADMIN_USERNAME", ADMIN[0])
            patch.setenv("MLFLOW_AUTH_ADMIN_PASSWORD", ADMIN[1])
            yield tracking_server.start(root, port=_free_port(), workers=1, auth=True)
    finally:
        tracking_server.stop(root)
        shutil.rmtree(root, ignore_errors=True)


def test_basic_auth_refuses_anonymous_requests_and_lets_its_user_log_a_run(auth_server, monkeypatch):
    from mlflow.exceptions import MlflowException

    search = f"{auth_server.url}/api/2.0/mlflow/experiments/search?max_results=1"
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(search, timeout=30)
    assert refused.value.code == 401
    monkeypatch.setenv("MLFLOW_TRACKING_USERNAME", ADMIN[0])
    monkeypatch.setenv("MLFLOW_TRACKING_PASSWORD", ADMIN[1])
    client = tracking_store.client_for(auth_server.url)
    experiment_id = client.create_experiment("auth-check")
    run = client.create_run(experiment_id)
    client.log_metric(run.info.run_id, "value", 1.5)
    client.set_terminated(run.info.run_id)
    logged = client.get_run(run.info.run_id)
    assert logged.info.status == "FINISHED" and logged.data.metrics == {"value": 1.5}
    monkeypatch.setenv("MLFLOW_TRACKING_PASSWORD", "wrong")
    with pytest.raises(MlflowException, match="401"):
        client.get_run(run.info.run_id)
