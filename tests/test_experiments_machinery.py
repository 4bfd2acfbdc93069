"""The experiment machinery (stage store, cells, MLflow tracking, sweeps) on tiny stages.

The tiny cell fits y = w x by gradient descent with a checkpoint per epoch; switches in its
config make the training raise, or SIGKILL its own process, on a chosen epoch the first time
only (a marker file remembers), which is how a crash and its resume are exercised.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from config_support import compose_config
from omegaconf import DictConfig

from mvvbench.base import tracking_store
from mvvbench.base.content_store import StageCache, stage_digest
from mvvbench.base.stages import Dataset, Stage, StageInputs, file_digest
from mvvbench.experiments.runner import ARTIFACTS_DIR, METRICS_FILE, Cell, run_cell

REPO = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
BUILDER = "test_experiments_machinery.build_tiny_cell"


# ---- the tiny cell ---------------------------------------------------------------------------


def _features(inputs: StageInputs) -> dict:
    data = np.load(inputs.paths["data"])
    np.save(inputs.work.out_dir / "x.npy", data[:, 0] * inputs.config["scale"])
    np.save(inputs.work.out_dir / "y.npy", data[:, 1])
    return {"rows": int(len(data))}


def _first_time(marker: Path) -> bool:
    if marker.exists():
        return False
    marker.write_text("tripped")
    return True


def _train(inputs: StageInputs) -> dict:
    config = inputs.config
    x = np.load(inputs.paths["features"] / "x.npy")
    y = np.load(inputs.paths["features"] / "y.npy")
    last = inputs.work.checkpoint_dir / "last.json"
    state = json.loads(last.read_text()) if last.is_file() else {"epoch": 0, "w": 0.0}
    log = inputs.work.checkpoint_dir.parent / "epochs.log"  # survives the stage: counts real work
    for epoch in range(state["epoch"], config["epochs"]):
        if epoch == config["raise_at_epoch"] and _first_time(Path(config["marker"])):
            raise RuntimeError(f"injected failure at epoch {epoch}")
        if epoch == config["kill_at_epoch"] and _first_time(Path(config["marker"])):
            os.kill(os.getpid(), signal.SIGKILL)
        time.sleep(config["sleep_s"])
        grad = float(np.mean((state["w"] * x - y) * x))
        state = {"epoch": epoch + 1, "w": state["w"] - config["lr"] * grad}
        last.write_text(json.dumps(state))
        with open(log, "a") as stream:
            stream.write(f"{epoch}\n")
        if inputs.logger is not None:
            inputs.logger.log_metrics({"train_loss": float(np.mean((state["w"] * x - y) ** 2))}, step=epoch)
    (inputs.work.out_dir / "model.pkl").write_bytes(json.dumps(state).encode())
    return {"w": state["w"]}


def _evaluate(inputs: StageInputs) -> None:
    w = json.loads((inputs.paths["model"] / "model.pkl").read_bytes())["w"]
    x = np.load(inputs.paths["features"] / "x.npy")
    y = np.load(inputs.paths["features"] / "y.npy")
    errors = np.abs(w * x - y)
    (inputs.work.out_dir / METRICS_FILE).write_text(json.dumps({"mean_error": float(errors.mean()), "w": w}))
    artifacts = inputs.work.out_dir / ARTIFACTS_DIR
    artifacts.mkdir()
    np.savetxt(artifacts / "errors.csv", errors, delimiter=",", header="error", comments="")


def build_tiny_cell(cfg: DictConfig, cache: StageCache) -> Cell:
    tiny = cfg.tiny
    data = Path(tiny.data).resolve()
    dataset = Dataset("tiny", data, file_digest(data))
    features = Stage("tiny_features", "1", {"scale": float(tiny.scale)}, {"data": dataset}, _features)
    train_config = {
        "epochs": int(tiny.epochs),
        "lr": float(tiny.lr),
        # failure switches are not part of the result, but keep the key honest: they are config
        "raise_at_epoch": int(tiny.raise_at_epoch),
        "kill_at_epoch": int(tiny.kill_at_epoch),
        "marker": str(tiny.marker),
        "sleep_s": float(tiny.get("sleep_s", 0.0)),
    }
    train = Stage("tiny_train", "1", train_config, {"features": features}, _train, trains=True)
    evaluate = Stage("tiny_eval", "1", {}, {"model": train, "features": features}, _evaluate)
    return Cell("table1", "tiny", {"scale": float(tiny.scale)}, evaluate, ((dataset, "train"),), data)


# ---- helpers ---------------------------------------------------------------------------------


@pytest.fixture
def workspace(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    x = rng.normal(size=64)
    np.save(tmp_path / "data.npy", np.stack([x, 3.0 * x + 0.01 * rng.normal(size=64)], axis=1))
    return tmp_path


def tiny_overrides(workspace: Path, store: str = "", **tiny: object) -> list[str]:
    """Overrides for the tiny cell; ``store`` names a separate store and cache under workspace."""
    values = {"scale": 1.0, "epochs": 6, "lr": 0.6, "raise_at_epoch": -1, "kill_at_epoch": -1}
    values.update(tiny)
    values.setdefault("marker", str(workspace / "marker"))
    return [
        f"tracking_uri=sqlite:///{workspace}/{store}mlflow.db",
        f"cache_dir={workspace}/{store}cache",
        f"experiment.cell_builder._target_={BUILDER}",
        "profile=smoke",
        f"+tiny.data={workspace}/data.npy",
        *(f"+tiny.{key}={value}" for key, value in values.items()),
    ]


def compose_run(overrides: list[str]) -> DictConfig:
    """The packaged ``run`` config with ``overrides`` (test_faults_sweeps imports this too)."""
    return compose_config("run", overrides)


def runs(workspace: Path, role: str = "cell") -> list:
    client = tracking_store.client_for(f"sqlite:///{workspace}/mlflow.db")
    experiment = client.get_experiment_by_name("mvvbench-table1")
    return client.search_runs([experiment.experiment_id], filter_string=f"tags.`mvvbench.role` = '{role}'")


def _env() -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(REPO)])}
    env.pop("MLFLOW_TRACKING_URI", None)
    return env


def sweep(workspace: Path, args: list[str], *, sweep_dir: str = "sweep") -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "mvvbench.cli", "run", "-m", f"hydra.sweep.dir={workspace}/{sweep_dir}", *args]
    return subprocess.run(command, cwd=workspace, env=_env(), capture_output=True, text=True, timeout=300)


# ---- the stage store -------------------------------------------------------------------------


def test_stage_digest_changes_with_config_and_inputs_only():
    base = stage_digest("train", "1", {"lr": 0.1, "epochs": 3}, {"features": "abc"})
    assert base == stage_digest("train", "1", {"epochs": 3, "lr": 0.1}, {"features": "abc"})
    assert base != stage_digest("train", "1", {"lr": 0.2, "epochs": 3}, {"features": "abc"})
    assert base != stage_digest("train", "1", {"lr": 0.1, "epochs": 3}, {"features": "abd"})
    assert base != stage_digest("train", "2", {"lr": 0.1, "epochs": 3}, {"features": "abc"})


def test_stage_is_computed_once_then_served_from_the_store(tmp_path):
    cache = StageCache(tmp_path)
    calls = []

    def compute(work):
        calls.append(1)
        (work.out_dir / "value.txt").write_text("42")
        return {"value": 42}

    first = cache.get_or_compute("answer", "d1", compute)
    second = cache.get_or_compute("answer", "d1", compute)
    assert (first.computed, second.computed) == (True, False)
    assert first.path == second.path and (second.path / "value.txt").read_text() == "42"
    assert len(calls) == 1 and cache.manifest("answer", "d1")["summary"] == {"value": 42}
    assert [e["event"] for e in cache.events()] == ["computed", "hit"]


def test_failed_stage_is_never_cached_and_keeps_its_checkpoints(tmp_path):
    cache = StageCache(tmp_path)

    def failing(work):
        (work.out_dir / "partial.txt").write_text("half")
        (work.checkpoint_dir / "last.ckpt").write_text("epoch 3")
        raise ValueError("boom")

    with pytest.raises(ValueError, match="boom"):
        cache.get_or_compute("train", "d2", failing)
    assert not cache.has("train", "d2")
    assert not any((tmp_path / "tmp").iterdir()), "the temporary output must be removed"
    assert (cache.checkpoint_dir("train", "d2") / "last.ckpt").read_text() == "epoch 3"

    def resuming(work):
        (work.out_dir / "model.ckpt").write_text((work.checkpoint_dir / "last.ckpt").read_text() + " -> done")

    output = cache.get_or_compute("train", "d2", resuming)
    assert (output.path / "model.ckpt").read_text() == "epoch 3 -> done"
    assert not cache.checkpoint_dir("train", "d2").exists(), "checkpoints go once the output is stored"


def _slow_compute_in_process(root: str, barrier) -> None:
    import time

    def compute(work):
        time.sleep(0.3)
        (work.out_dir / "pid.txt").write_text(str(os.getpid()))

    barrier.wait()
    StageCache(root).get_or_compute("shared", "d3", compute)


def test_two_processes_computing_one_stage_compute_it_once(tmp_path):
    context = multiprocessing.get_context("spawn")
    barrier = context.Barrier(2)
    workers = [context.Process(target=_slow_compute_in_process, args=(str(tmp_path), barrier)) for _ in range(2)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join(timeout=60)
    assert [w.exitcode for w in workers] == [0, 0]
    events = StageCache(tmp_path).events()
    assert sorted(e["event"] for e in events) == ["computed", "hit"]
    assert (StageCache(tmp_path).object_path("shared", "d3") / "pid.txt").is_file()


# ---- cells and tracking ----------------------------------------------------------------------


def test_cell_run_logs_contract_fields_and_rerun_reuses_it(workspace):
    cfg = compose_run(tiny_overrides(workspace))
    first = run_cell(cfg)
    assert not first.reused and set(first.computed_stages) == {"tiny_features", "tiny_train", "tiny_eval"}
    assert first.metrics["w"] == pytest.approx(3.0, abs=0.2)

    (cell,) = runs(workspace)
    (parent,) = runs(workspace, "sweep")
    tags = cell.data.tags
    assert cell.info.status == "FINISHED" and parent.info.status == "FINISHED"
    assert tags["mlflow.parentRunId"] == parent.info.run_id
    assert tags["mvvbench.table"] == "table1" and tags["mvvbench.row"] == "tiny"
    assert tags["mvvbench.profile"] == "smoke" and tags["mvvbench.git_commit"]
    assert tags["mvvbench.versions"].startswith("python ") and "numpy " in tags["mvvbench.versions"]
    assert tags["mvvbench.capture_path"] == str(workspace / "data.npy")
    assert cell.data.params["scale"] == "1.0" and cell.data.params["row"] == "tiny"
    assert cell.data.metrics["mean_error"] == pytest.approx(first.metrics["mean_error"])
    client = tracking_store.client_for(f"sqlite:///{workspace}/mlflow.db")
    history = client.get_metric_history(cell.info.run_id, "train/loss")
    assert [m.step for m in history] == list(range(6)), "per-epoch metrics go through Lightning's logger"
    assert history[-1].value < history[0].value
    artifacts = {a.path for a in client.list_artifacts(cell.info.run_id)}
    assert {"config.yaml", "errors.csv", "model"} <= artifacts
    (dataset_input,) = client.get_run(cell.info.run_id).inputs.dataset_inputs
    assert dataset_input.dataset.name == "tiny" and dataset_input.dataset.digest

    computed_before = [e for e in StageCache(workspace / "cache").events() if e["event"] == "computed"]
    second = run_cell(cfg)
    assert second.reused and second.run_id == first.run_id
    assert {name: second.metrics[name] for name in first.metrics} == first.metrics
    assert len(runs(workspace)) == 1, "a finished cell is reused, not logged again"
    computed_after = [e for e in StageCache(workspace / "cache").events() if e["event"] == "computed"]
    assert computed_after == computed_before


def test_changed_config_makes_a_new_cell_that_reuses_unchanged_stages(workspace):
    run_cell(compose_run(tiny_overrides(workspace)))
    longer = run_cell(compose_run(tiny_overrides(workspace, epochs=8)))
    assert set(longer.computed_stages) == {"tiny_train", "tiny_eval"}, "the features stage is shared"
    assert len(runs(workspace)) == 2


def test_failed_cell_ends_failed_with_its_error_and_the_rerun_resumes_training(workspace):
    cfg = compose_run(tiny_overrides(workspace, raise_at_epoch=3))
    with pytest.raises(RuntimeError, match="injected failure at epoch 3"):
        run_cell(cfg)
    (failed,) = runs(workspace)
    assert failed.info.status == "FAILED"
    assert "injected failure at epoch 3" in failed.data.tags["mvvbench.error"]
    (parent,) = runs(workspace, "sweep")
    assert parent.info.status == "FAILED"
    cache = StageCache(workspace / "cache")
    assert not any(e["event"] == "computed" and e["stage"] == "tiny_train" for e in cache.events())

    resumed = run_cell(cfg)
    epochs = (cache.root / "checkpoints" / "tiny_train" / "epochs.log").read_text().split()
    assert epochs == ["0", "1", "2", "3", "4", "5"], "training resumed at epoch 3 instead of restarting"
    assert run_cell(cfg).reused
    uninterrupted = run_cell(compose_run(tiny_overrides(workspace, store="clean-")))
    assert uninterrupted.metrics["w"] == resumed.metrics["w"]
    statuses = sorted(r.info.status for r in runs(workspace))
    assert statuses == ["FAILED", "FINISHED"] and not any(r.info.status == "RUNNING" for r in runs(workspace, "sweep"))


# ---- sweeps through Hydra's launchers (subprocesses) -----------------------------------------


def _sweep_args(workspace: Path, scales: str, **tiny: object) -> list[str]:
    return tiny_overrides(workspace, scale=scales, epochs=4, **tiny)


def _assert_sweep_tracked(workspace: Path, scales: list[float]) -> None:
    cells = [r for r in runs(workspace) if r.info.status == "FINISHED"]
    assert sorted(float(r.data.params["scale"]) for r in cells) == scales
    parents = {r.info.run_id: r for r in runs(workspace, "sweep")}
    assert all(r.data.tags["mlflow.parentRunId"] in parents for r in cells)
    assert not [r for r in [*runs(workspace), *parents.values()] if r.info.status == "RUNNING"]


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["joblib", "submitit_local"])
def test_sweep_runs_cells_in_parallel_workers_under_one_parent(workspace, launcher):
    args = _sweep_args(workspace, "1.0,2.0", kill_at_epoch=-1, marker=workspace / "marker")
    extra = ["hydra.launcher.n_jobs=2"] if launcher == "joblib" else ["hydra.launcher.timeout_min=5"]
    result = sweep(workspace, [*args, f"hydra/launcher={launcher}", *extra])
    assert result.returncode == 0, result.stderr[-3000:]
    _assert_sweep_tracked(workspace, [1.0, 2.0])
    assert len(runs(workspace, "sweep")) == 1
    assert runs(workspace, "sweep")[0].info.status == "FINISHED"


@pytest.mark.slow
def test_sweep_killed_mid_cell_resumes_to_the_results_of_an_uninterrupted_one(workspace):
    # Only the scale-2 cell has an untripped marker: it SIGKILLs the whole sweep at its epoch 2.
    for scale in ("1.0", "3.0"):
        (workspace / f"marker-{scale}").write_text("already tripped")
    args = _sweep_args(workspace, "1.0,2.0,3.0", kill_at_epoch=2, marker=f"{workspace}/marker-${{tiny.scale}}")
    killed = sweep(workspace, args, sweep_dir="killed")
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-3000:]
    assert [r.info.status for r in runs(workspace)] == ["RUNNING", "FINISHED"]  # newest first

    resumed = sweep(workspace, args, sweep_dir="resumed")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "reusing finished run" in resumed.stdout
    _assert_sweep_tracked(workspace, [1.0, 2.0, 3.0])
    orphan = [r for r in runs(workspace) if r.info.status == "FAILED"]
    assert len(orphan) == 1 and "worker died" in orphan[0].data.tags["mvvbench.error"]
    statuses = sorted(r.info.status for r in runs(workspace, "sweep"))
    assert statuses == ["FAILED", "FINISHED"], "the killed sweep's parent is marked FAILED, not left RUNNING"
    epochs = (workspace / "cache" / "checkpoints" / "tiny_train" / "epochs.log").read_text().split()
    assert len(epochs) == 3 * 4, "no epoch ran twice: the killed training resumed from its checkpoint"

    finished = {float(r.data.params["scale"]): r.data.metrics["w"] for r in runs(workspace) if r.info.status == "FINISHED"}
    for scale, w in finished.items():
        clean = compose_run(
            tiny_overrides(workspace, store="clean-", scale=scale, epochs=4, kill_at_epoch=2, marker=f"{workspace}/marker-{scale}")
        )
        assert run_cell(clean).metrics["w"] == w


@pytest.mark.slow
def test_sigterm_ends_the_cell_and_its_sweep_failed_not_running(workspace):
    args = tiny_overrides(workspace, epochs=200, sleep_s=0.5)
    command = [sys.executable, "-m", "mvvbench.cli", "run", f"hydra.run.dir={workspace}/single", *args]
    process = subprocess.Popen(command, cwd=workspace, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (workspace / "cache" / "checkpoints" / "tiny_train" / "epochs.log").exists():
            assert process.poll() is None, process.stdout.read().decode()[-3000:]
            time.sleep(0.5)
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode != 0
    (cell,) = runs(workspace)
    (parent,) = runs(workspace, "sweep")
    assert (cell.info.status, parent.info.status) == ("FAILED", "FAILED")
    assert "SIGTERM" in cell.data.tags["mvvbench.error"]
