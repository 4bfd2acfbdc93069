"""``mvvbench`` with no arguments: datasets, both table sweeps, the report, in one command.

1. Synthesise ROM and Ballet at the profile's sizes under ``data_dir`` (skipped when the files
   are there, valid, and were written by the same synth config: a stamp file remembers it).
2. Run ``mvvbench run -m experiment=table1`` and then ``experiment=table2`` (subprocesses, so
   each sweep is exactly what a user would run; their progress streams to this console), then,
   where the profile asks for it (``main_job.table2_vox``), ``experiment=table2_vox``: VOX's
   Table 2 cells at the paper's configuration.
3. Where the profile asks for it (``main_job.learning_curve``), run ``mvvbench run -m
   experiment=learning_curve`` on the same captures (its stride-1 cells reuse Table 2's stages).
4. Where the profile asks for it (``main_job.robustness``), synthesise the robustness study's ROM
   capture of every setting (``robustness.settings``, at ``robustness.rom``'s size; skipped as in 1)
   and run ``mvvbench run -m experiment=robustness``.
5. Write the report from the tracked runs and say where it is and how to open the MLflow UI.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from mvvbench.base import config_checks
from mvvbench.base.paths import CONF_DIR
from mvvbench.base.plugins import with_plugin_search_path
from mvvbench.capture.validation import validate_capture

# The experiment key of the captures each dataset role is read from (run.yaml's `experiment` node).
ROLE_CAPTURES = {"classification": "classification_capture", "estimation": "estimation_captures"}
TABLES = ("table1", "table2")


def _compose(config_name: str, overrides: Sequence[str]) -> DictConfig:
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name, overrides=list(overrides))


def _stamp_path(output: Path) -> Path:
    return output.parent / f".{output.name}.synth.json"


def _valid_existing(output: Path, config_digest: str) -> bool:
    """True when ``output`` holds captures that validate and were written by this synth config."""
    from mvvbench.capture.errors import CaptureError
    from mvvbench.capture.reader import open_capture
    from mvvbench.experiments.common import capture_files

    stamp = _stamp_path(output)
    if not stamp.is_file() or json.loads(stamp.read_text()).get("config_digest") != config_digest:
        return False
    try:
        return all(validate_capture(open_capture(path)).ok for path in capture_files(output))
    except (CaptureError, FileNotFoundError, OSError):
        return False


def _synthesise(label: str, output: Path, profile: str, overrides: Sequence[str]) -> None:
    """``mvvbench synth OVERRIDES profile=PROFILE output=OUTPUT``, unless the stamp says it is there."""
    from mvvbench.studio import synthesise

    synth_cfg = _compose("synth", [*overrides, f"profile={profile}", f"output={output}"])
    digest = hashlib.sha256(OmegaConf.to_yaml(synth_cfg, resolve=True).encode()).hexdigest()
    if _valid_existing(output, digest):
        print(f"[mvvbench] {label}: {output} is there and valid; not synthesised again")
        return
    started = time.time()
    print(f"[mvvbench] synthesising {label} ({profile} profile) into {output}")
    output.parent.mkdir(parents=True, exist_ok=True)
    synthesise(synth_cfg, output)
    _stamp_path(output).write_text(json.dumps({"config_digest": digest, "profile": profile}))
    print(f"[mvvbench] {label}: done in {time.time() - started:.0f} s")


def synthesise_datasets(run_cfg: DictConfig, profile: str) -> dict[str, Path]:
    """The dataset of each role (``main_job.datasets``: ROM for classification, Ballet for estimation)
    where the tables read that role's captures under ``run_cfg.data_dir``, at ``profile``; returns
    ``{dataset: path}``. A dataset whose config declares another role is refused."""
    data_dir = Path(run_cfg.data_dir)
    paths = {}
    for role, dataset in run_cfg.main_job.datasets.items():
        declared = _compose("synth", [f"dataset={dataset}"]).dataset.role
        if declared != role or role not in ROLE_CAPTURES:
            raise ValueError(
                f"main_job.datasets.{role}={dataset}: conf/dataset/{dataset}.yaml declares role {declared!r}; "
                f"the roles the tables read are {sorted(ROLE_CAPTURES)}"
            )
        paths[dataset] = (data_dir / run_cfg.experiment[ROLE_CAPTURES[role]]).resolve()
        _synthesise(dataset, paths[dataset], profile, [f"dataset={dataset}"])
    return paths


def synthesise_robustness_captures(robustness_cfg: DictConfig, profile: str) -> dict[str, Path]:
    """The robustness study's ROM capture of every setting (``robustness_cfg``: the run config with
    ``experiment=robustness``), at ``robustness.rom``'s size; returns ``{setting: path}``."""
    from mvvbench.experiments import robustness

    paths = {}
    for name, setting in robustness.capture_settings(robustness_cfg).items():
        paths[name] = robustness.capture_path(robustness_cfg, name).resolve()
        _synthesise(f"rom ({name})", paths[name], profile, ["dataset=rom", *robustness.synth_overrides(robustness_cfg, setting)])
    return paths


def parallel_overrides(jobs: int) -> list[str]:
    """Sweep overrides that run ``jobs`` cells side by side: Hydra's joblib launcher, whose worker
    processes get ``cores // jobs`` BLAS/OpenMP threads each (so torch does not oversubscribe), one
    feature-extraction process per cell, and no progress bars inside cells (two workers' bars would
    overwrite each other; each cell still prints a line when it starts and when it ends). ``jobs`` 1:
    none (one cell after another)."""
    if jobs < 1:
        raise ValueError(f"main_job.sweep_jobs must be >= 1, got {jobs}")
    if jobs == 1:
        return []
    return [
        "hydra/launcher=joblib",
        f"hydra.launcher.n_jobs={jobs}",
        "experiment.feature_workers=1",
        "experiment.progress=false",
        "train.enable_progress_bar=false",
    ]


def run_sweep(table: str, overrides: Sequence[str]) -> None:
    """``mvvbench run -m experiment=<table> <overrides>`` in a subprocess; raises if it fails."""
    command = [sys.executable, "-m", "mvvbench.cli", "run", "-m", f"experiment={table}", *overrides]
    print(f"[mvvbench] {table}: {' '.join(command[2:])}", flush=True)
    started = time.time()
    package_root = str(Path(__file__).resolve().parents[2])  # so the child imports this very package
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [package_root, os.environ.get("PYTHONPATH")]))}
    subprocess.run(command, check=True, env=env)
    print(f"[mvvbench] {table}: sweep finished in {time.time() - started:.0f} s", flush=True)


def main(overrides: Sequence[str] | None = None) -> Path:
    """The main job; ``overrides`` are Hydra overrides of ``conf/run.yaml`` (default profile quick)."""
    overrides = with_plugin_search_path(overrides or [])  # installed plug-ins' configs, as every command has them
    run_cfg = _compose("run", overrides)
    config_checks.check(run_cfg)  # before anything is synthesised
    profile = str(run_cfg.profile_name)
    started = time.time()
    synthesise_datasets(run_cfg, profile)
    sweep_overrides = parallel_overrides(int(run_cfg.main_job.sweep_jobs))
    for table in TABLES:
        run_sweep(table, [*sweep_overrides, *overrides])
    if run_cfg.main_job.table2_vox:
        run_sweep("table2_vox", [*sweep_overrides, *overrides])
    if run_cfg.main_job.learning_curve:
        run_sweep("learning_curve", [*sweep_overrides, *overrides])
    if run_cfg.main_job.robustness:
        synthesise_robustness_captures(_compose("run", [*overrides, "experiment=robustness"]), profile)
        run_sweep("robustness", [*sweep_overrides, *overrides])
    from mvvbench.base.mlflow_links import CELL_VIEW, store_links
    from mvvbench.report import write_report

    tracking_uri = str(run_cfg.tracking_uri)
    report_cfg = _compose("report", [f"profile={profile}"])
    out_dir = Path(report_cfg.out_dir).resolve()
    command = " ".join(["mvvbench", *overrides])
    write_report(tracking_uri, out_dir, command=command, settings=report_cfg.report)
    minutes = (time.time() - started) / 60
    print(f"\n[mvvbench] main job finished in {minutes:.1f} min")
    print(f"[mvvbench] report: {out_dir / 'index.md'}")
    print(f"[mvvbench] MLflow UI: mlflow ui --backend-store-uri {tracking_uri}  (then open {run_cfg.tracking.ui_url}), then:")
    print("\n".join(store_links(tracking_uri, str(run_cfg.tracking.ui_url), view=CELL_VIEW)))
    return out_dir
