"""The main job's sweep settings (the job itself runs end to end in tests/test_report_end_to_end.py)."""

from __future__ import annotations

import pytest

from mvvbench.experiments.main_job import parallel_overrides


def test_one_sweep_job_runs_cells_one_after_another_with_no_launcher_override() -> None:
    assert parallel_overrides(1) == []


def test_parallel_sweep_jobs_use_the_joblib_launcher_with_one_feature_process_and_no_bars_per_cell() -> None:
    overrides = parallel_overrides(2)
    assert "hydra/launcher=joblib" in overrides and "hydra.launcher.n_jobs=2" in overrides
    assert "experiment.feature_workers=1" in overrides
    assert {"experiment.progress=false", "train.enable_progress_bar=false"} <= set(overrides)


def test_zero_sweep_jobs_is_refused_naming_the_key() -> None:
    with pytest.raises(ValueError, match="main_job.sweep_jobs"):
        parallel_overrides(0)
