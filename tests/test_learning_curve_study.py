"""The learning curve's config and cells (conf/experiment/learning_curve.yaml, mvvbench.experiments.learning_curve):
NN and REG at every declared training stride and Ballet fold, each stride a cell of its own filed under its own
table and MLflow experiment with the stride as params, a stride-1 cell made of Table 2's very stages, and no
estimator registered."""

from __future__ import annotations

from pathlib import Path

import pytest
from capture_support import metadata, rectangle_image, ring_cameras
from hydra.core.override_parser.overrides_parser import OverridesParser

from mvvbench.base import tracking_store
from mvvbench.base.content_store import StageCache
from mvvbench.base.paths import CONF_DIR
from mvvbench.base.stages import Stage
from mvvbench.capture.format import FrameLabel
from mvvbench.capture.writer import CaptureWriter
from mvvbench.experiments import learning_curve, table2
from mvvbench.experiments.cli import check_captures
from mvvbench.experiments.runner import resolved_container
from mvvbench.experiments.tracking import cell_params

SMOKE = ["experiment=learning_curve", "profile=smoke"]
# Ballet-like sequences of different lengths; the smoke profile's fold 0 of 2 holds out the first three names.
SEQUENCE_FRAMES = {"s0": 3, "s1": 4, "s2": 5, "s3": 6, "s4": 7}
FOLD0_TRAINING_FRAMES = SEQUENCE_FRAMES["s3"] + SEQUENCE_FRAMES["s4"]


def write_labelled_capture(path: Path, *, dataset: str, labels: list[FrameLabel]) -> Path:
    """One frame per label, seen by two cameras."""
    rig = ring_cameras(2)
    path.parent.mkdir(parents=True, exist_ok=True)
    with CaptureWriter(path, metadata=metadata(2, dataset=dataset, sequence=labels[0].sequence), cameras=rig) as writer:
        for f, label in enumerate(labels):
            images = [rectangle_image(c, f, cam.width, cam.height) for c, cam in enumerate(rig)]
            writer.write_frame(1_000 + f * 40_000_000, images, label=label)
    return path


@pytest.fixture(scope="module")
def captures(tmp_path_factory) -> Path:
    """``data/ballet/<sequence>.mcap`` (:data:`SEQUENCE_FRAMES`) and a three-performer ``data/rom.mcap`` for NN's CNN1."""
    root = tmp_path_factory.mktemp("learning_curve")
    for name, frames in SEQUENCE_FRAMES.items():
        write_labelled_capture(
            root / "data" / "ballet" / f"{name}.mcap", dataset="ballet", labels=[FrameLabel(-1, "", "dancer", name)] * frames
        )
    rom = [FrameLabel(f % 2, ("t_pose", "squat")[f % 2], f"performer_{f // 2:02d}", "rom") for f in range(6)]
    write_labelled_capture(root / "data" / "rom.mcap", dataset="rom", labels=rom)
    return root


def workspace(root: Path) -> list[str]:
    return [f"data_dir={root / 'data'}", f"cache_dir={root / 'cache'}", "experiment.fold=0"]


def sweep_values(cfg, key: str) -> list[str]:
    """The values the experiment's own sweep gives ``key``."""
    (override,) = OverridesParser.create().parse_overrides([f"{key}={cfg.hydra.sweeper.params[key]}"])
    return [str(v) for v in override.sweep_iterator()] if override.is_sweep_override() else [str(override.value())]


def stages(stage: Stage) -> dict[str, str]:
    """name -> digest of every stage ``stage`` is built from, itself included."""
    found = {stage.name: stage.digest}
    for value in stage.inputs.values():
        if isinstance(value, Stage):
            found |= stages(value)
    return found


def test_the_sweep_runs_nn_and_reg_at_every_declared_stride_and_ballet_fold(compose_config):
    cfg = compose_config("run", [*SMOKE, "learning_curve.strides=[16,3,1]"], return_hydra_config=True)
    assert sweep_values(cfg, "table2_method") == ["reg", "nn"]
    assert sweep_values(cfg, "experiment.ballet_train_stride") == ["16", "3", "1"], "the declared strides, in order"
    assert sweep_values(cfg, "experiment.fold") == [str(f) for f in range(cfg.experiment.ballet_folds)]
    assert cfg.model.fc == cfg.train.fc_widths[-1], "one FC width, the widest"
    assert cfg.representation.dynthresh.enabled is True
    assert cfg.tracking.log_models == "none"


def test_the_shipped_strides_thin_the_training_frames_down_to_an_eighth(compose_config):
    strides = list(compose_config("run", SMOKE).learning_curve.strides)
    assert strides == sorted(set(strides), reverse=True) and strides[-1] == 1, "distinct, every frame last (Table 2's own cells)"
    assert all(a % b == 0 for a, b in zip(strides, strides[1:])), "each thinner set is part of the next (every 8th is among every 4th)"


def test_the_main_job_runs_the_learning_curve_at_the_study_profile_only(compose_config):
    assert compose_config("run", ["profile=study"]).main_job.learning_curve is True
    for profile in ("smoke", "quick", "paper"):
        assert compose_config("run", [f"profile={profile}"]).main_job.learning_curve is False


@pytest.mark.parametrize("method", ["reg", "nn"])
def test_each_stride_is_a_cell_of_its_own_filed_under_its_own_table_with_the_stride_as_params(method, captures, compose_config):
    cells = {}
    for stride in (8, 4, 2, 1):
        cfg = compose_config("run", [*SMOKE, *workspace(captures), f"table2_method={method}", f"experiment.ballet_train_stride={stride}"])
        cells[stride] = learning_curve.build_cell(cfg, StageCache(cfg.cache_dir))
    assert len({cell.digest for cell in cells.values()}) == len({cell.final.digest for cell in cells.values()}) == 4
    for stride, cell in cells.items():
        assert (cell.table, cell.row) == ("learning_curve", method.upper())
        assert {k: cell.params[k] for k in ("train_stride", "setting", "train_frames", "fold", "dynthresh")} == {
            "train_stride": stride,
            "setting": f"1/{stride}",
            "train_frames": -(-FOLD0_TRAINING_FRAMES // stride),
            "fold": "0",
            "dynthresh": True,
        }
    assert tracking_store.EXPERIMENTS[cell.table] == "mvvbench-learning-curve" != tracking_store.EXPERIMENTS["table2"]
    logged = cell_params(resolved_container(cfg), table=cell.table, row=cell.row, profile="smoke", params=cell.params)
    options = "regression_model.network.arch" if method == "reg" else "embedding.nn.algorithm"
    assert {"train_stride", "setting", "train_frames", options} <= set(logged), "the stride and the method's own options"


@pytest.mark.parametrize("method", ["reg", "nn"])
def test_a_stride_1_cell_is_made_of_table2s_stages_and_a_thinner_one_refits_only_the_estimator(method, captures, compose_config):
    table2_overrides = ["experiment=table2", "profile=smoke", *workspace(captures), f"table2_method={method}"]
    table2_cfg = compose_config("run", [*table2_overrides, "representation.dynthresh.enabled=true"])
    table2_cell = table2.build_cell(table2_cfg, StageCache(table2_cfg.cache_dir))
    built = {}
    for stride in (1, 4):
        cfg = compose_config("run", [*SMOKE, *workspace(captures), f"table2_method={method}", f"experiment.ballet_train_stride={stride}"])
        built[stride] = learning_curve.build_cell(cfg, StageCache(cfg.cache_dir))
    assert built[1].final.digest == table2_cell.final.digest, "every stage shared with Table 2's cell (the stage store)"
    assert built[1].digest != table2_cell.digest, "but not Table 2's MLflow cell: neither reuses the other's run"
    shared, refitted = (("features_joined",), ("cnn2",)) if method == "reg" else (("cnn1", "descriptors"), ("embedding", "facing"))
    thinner, full = stages(built[4].final), stages(table2_cell.final)
    assert all(thinner[name] == full[name] for name in shared), "the features (and NN's CNN1) are Table 2's"
    assert all(thinner[name] != full[name] for name in refitted)


def test_registering_an_estimator_is_refused(captures, compose_config):
    cfg = compose_config("run", [*SMOKE, *workspace(captures), "tracking.log_models=paper_split"])
    with pytest.raises(ValueError, match=r"tracking.log_models=paper_split: the learning curve registers no estimator"):
        learning_curve.build_cell(cfg, StageCache(cfg.cache_dir))


def test_a_missing_rom_capture_is_named_before_the_sweep_only_where_nn_needs_it(captures, tmp_path):
    ballet_only = tmp_path / "data"
    (ballet_only / "ballet").mkdir(parents=True)
    for path in (captures / "data" / "ballet").glob("*.mcap"):
        (ballet_only / "ballet" / path.name).symlink_to(path)
    overrides = [*SMOKE, f"data_dir={ballet_only}", f"tracking_uri=sqlite:///{tmp_path}/m.db"]
    with pytest.raises(FileNotFoundError, match=r"rom\.mcap: no rom capture there \(experiment learning_curve reads it"):
        check_captures(CONF_DIR, overrides, multirun=True)
    check_captures(CONF_DIR, [*overrides, "table2_method=reg"], multirun=True)


@pytest.mark.parametrize(
    ("asked", "sweeps"), [("false", ["table1", "table2", "table2_vox"]), ("true", ["table1", "table2", "table2_vox", "learning_curve"])]
)
def test_the_main_job_runs_the_learning_curve_after_table2_when_asked(asked, sweeps, monkeypatch, tmp_path):
    from mvvbench import report
    from mvvbench.experiments import main_job

    calls: list[str] = []
    monkeypatch.setattr(main_job, "synthesise_datasets", lambda cfg, profile: calls.append("tables' captures"))
    monkeypatch.setattr(main_job, "synthesise_robustness_captures", lambda cfg, profile: calls.append("robustness captures"))
    monkeypatch.setattr(main_job, "run_sweep", lambda table, overrides: calls.append(table))
    monkeypatch.setattr(report, "write_report", lambda *args, **kwargs: calls.append("report"))
    main_job.main(["profile=smoke", f"main_job.learning_curve={asked}", f"data_dir={tmp_path}", f"tracking_uri=sqlite:///{tmp_path}/m.db"])
    assert calls == ["tables' captures", *sweeps, "report"], "no captures of its own: Table 2's"
