"""The robustness study's config and cells (conf/experiment/robustness.yaml, mvvbench.experiments.robustness):
every setting is swept and read from a capture of its own, its cells are Table 1's filed under their own
table and MLflow experiment with the setting as params, and a capture made otherwise is refused."""

from __future__ import annotations

from pathlib import Path

import pytest
from capture_support import metadata, rectangle_image, ring_cameras
from hydra.core.override_parser.overrides_parser import OverridesParser

from mvvbench.base import tracking_store
from mvvbench.base.content_store import StageCache
from mvvbench.base.paths import CONF_DIR
from mvvbench.capture.format import FrameLabel
from mvvbench.capture.writer import CaptureWriter
from mvvbench.experiments import robustness, table1
from mvvbench.experiments.cli import check_captures
from mvvbench.experiments.runner import resolved_container
from mvvbench.experiments.tracking import cell_params

SMOKE = ["experiment=robustness", "profile=smoke"]
ROWS = ("dft_svm", "cnn1_da1", "cnn1_da2", "cnn1_da2_svm", "joints_svm", "spatial_svm")


def write_rom_like_capture(path: Path, *, facing_spread_deg: float, twins: str, performers: int = 3) -> Path:
    """Two labelled frames per performer, with the synthetic studio's record of how the capture was made."""
    rig = ring_cameras(2)
    extra = {"performers": "[]", "twins": twins, "facing_spread_deg": f"{facing_spread_deg:g}"}
    path.parent.mkdir(parents=True, exist_ok=True)
    with CaptureWriter(path, metadata=metadata(2, dataset="rom", extra=extra), cameras=rig) as writer:
        for f in range(2 * performers):
            images = [rectangle_image(c, f, cam.width, cam.height) for c, cam in enumerate(rig)]
            label = FrameLabel(f % 2, ("t_pose", "squat")[f % 2], f"performer_{f // 2:02d}", "rom")
            writer.write_frame(1_000 + f * 40_000_000, images, label=label)
    return path


def sweep_values(cfg, key: str) -> list[str]:
    """The values the experiment's own sweep gives ``key``."""
    (override,) = OverridesParser.create().parse_overrides([f"{key}={cfg.hydra.sweeper.params[key]}"])
    return [str(v) for v in override.sweep_iterator()] if override.is_sweep_override() else [str(override.value())]


def test_the_sweep_runs_every_setting_table1_row_and_configured_fold(compose_config):
    cfg = compose_config("run", [*SMOKE, "robustness.folds=1"], return_hydra_config=True)
    assert sweep_values(cfg, "robustness.setting") == list(cfg.robustness.settings), "every setting, in the config's order"
    assert sweep_values(cfg, "table1_row") == list(ROWS)
    assert sweep_values(cfg, "experiment.fold") == ["0"]
    assert cfg.model.fc == cfg.train.fc_widths[-1], "one FC width, the widest"


def test_the_shipped_settings_span_facing_0_to_180_with_both_kinds_of_twins(compose_config):
    settings = robustness.capture_settings(compose_config("run", SMOKE)).values()
    natural = sorted(s.facing_spread_deg for s in settings if s.twins == "natural")
    assert natural[0] == 0 and natural[-1] == 180 and 30 in natural, "Table 1's own facing among them"
    assert {s.twins for s in settings} == {"natural", "exact"}


def test_each_setting_reads_a_capture_of_its_own_under_data_dir(compose_config, tmp_path):
    cfg = compose_config("run", [*SMOKE, f"data_dir={tmp_path}"])
    paths = {name: robustness.capture_path(cfg, name) for name in cfg.robustness.settings}
    assert len(set(paths.values())) == len(paths)
    assert all(path.parent == tmp_path / "robustness" and path.name == f"rom_{name}.mcap" for name, path in paths.items())
    assert (
        paths["facing90_natural"]
        == tmp_path / compose_config("run", [*SMOKE, "robustness.setting=facing90_natural"]).experiment.classification_capture
    )


def test_synth_overrides_make_the_setting_at_the_studys_rom_size(compose_config):
    cfg = compose_config("run", [*SMOKE, "robustness.rom.performers=4", "robustness.rom.repetitions=2"])
    setting = robustness.capture_settings(cfg)["facing180_exact"]
    overrides = robustness.synth_overrides(cfg, setting)
    synth = compose_config("synth", ["dataset=rom", "profile=smoke", "output=x.mcap", *overrides])
    assert (synth.dataset.facing_spread_deg, synth.dataset.twins) == (180, "exact")
    assert (synth.studio.rom.performers, synth.studio.rom.repetitions) == (4, 2)


def test_two_names_for_one_setting_are_refused(compose_config):
    cfg = compose_config("run", [*SMOKE, "+robustness.settings.again={facing_spread_deg:90,twins:natural}"])
    with pytest.raises(ValueError, match="facing90_natural and again are the same setting"):
        robustness.capture_settings(cfg)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("twins=mirror", "twins = mirror: must be one of natural, exact"),
        ("facing_spread_deg=200", r"facing_spread_deg = 200.0: must be a number in \[0, 180\]"),
    ],
)
def test_a_setting_out_of_range_is_refused_naming_it_by_the_datasets_own_rule(override, message, compose_config):
    cfg = compose_config("run", [*SMOKE, f"robustness.settings.facing90_natural.{override}"])
    with pytest.raises(ValueError, match=f"^robustness.settings.facing90_natural.{message}$"):
        robustness.capture_settings(cfg)


def test_the_main_job_runs_the_study_at_the_study_profile_only(compose_config):
    assert compose_config("run", ["profile=study"]).main_job.robustness is True
    for profile in ("smoke", "quick", "paper"):
        assert compose_config("run", [f"profile={profile}"]).main_job.robustness is False


def test_the_study_profile_keeps_a_fold_count_the_profile_has(compose_config):
    cfg = compose_config("run", ["experiment=robustness", "profile=study"])
    assert 1 <= cfg.robustness.folds <= cfg.experiment.rom_folds
    assert cfg.robustness.rom.performers >= cfg.experiment.rom_folds, "a performer in every fold"


@pytest.fixture()
def captures(compose_config, tmp_path) -> Path:
    """A ROM-like capture of every setting under ``tmp_path``, each made as its setting says."""
    cfg = compose_config("run", [*SMOKE, f"data_dir={tmp_path}"])
    for name, setting in robustness.capture_settings(cfg).items():
        write_rom_like_capture(robustness.capture_path(cfg, name), facing_spread_deg=setting.facing_spread_deg, twins=setting.twins)
    return tmp_path


def test_cells_are_table1_cells_filed_under_their_own_table_with_the_setting_as_params(compose_config, captures):
    overrides = [*SMOKE, f"data_dir={captures}", f"cache_dir={captures / 'cache'}", "table1_row=dft_svm", "experiment.fold=0"]
    cells = {}
    for name in ("facing0_natural", "facing180_exact"):
        cfg = compose_config("run", [*overrides, f"robustness.setting={name}"])
        cells[name] = robustness.build_cell(cfg, StageCache(cfg.cache_dir))
    cell = cells["facing180_exact"]
    assert (cell.table, cell.row) == ("robustness", "DFT+SVM")
    assert {k: cell.params[k] for k in ("setting", "facing_spread_deg", "twins", "descriptor", "fold")} == {
        "setting": "facing180_exact",
        "facing_spread_deg": 180.0,
        "twins": "exact",
        "descriptor": "DFT",
        "fold": "0",
    }
    assert cell.capture_path == (captures / "robustness" / "rom_facing180_exact.mcap").resolve()
    assert cells["facing0_natural"].digest != cell.digest, "each setting is a cell of its own"
    table1_cell = table1.build_cell(cfg, StageCache(cfg.cache_dir))
    assert table1_cell.final.digest == cell.final.digest, "the same stages as Table 1's cell on that capture (shared in the store)"
    assert table1_cell.digest != cell.digest, "but not Table 1's MLflow cell: neither reuses the other's run"
    assert tracking_store.EXPERIMENTS[cell.table] == "mvvbench-robustness" != tracking_store.EXPERIMENTS["table1"]
    logged = cell_params(resolved_container(cfg), table=cell.table, row=cell.row, profile="smoke", params=cell.params)
    assert {"setting", "facing_spread_deg", "twins", "classifier.C_grid"} <= set(logged), "the setting and the SVM's options"


def test_a_capture_made_with_another_setting_is_refused_with_the_command_that_makes_it(compose_config, captures):
    cfg = compose_config("run", [*SMOKE, f"data_dir={captures}", "robustness.setting=facing90_natural"])
    write_rom_like_capture(robustness.capture_path(cfg, "facing90_natural"), facing_spread_deg=30, twins="natural")
    with pytest.raises(
        ValueError, match=r"facing_spread_deg=30, twins=natural, but robustness setting facing90_natural .*dataset\.facing_spread_deg=90"
    ):
        robustness.build_cell(cfg, StageCache(captures / "cache"))


def test_too_many_folds_are_refused_naming_both_keys(compose_config, captures):
    cfg = compose_config("run", [*SMOKE, f"data_dir={captures}", "robustness.folds=3"])
    with pytest.raises(ValueError, match=r"robustness.folds=3 must be between 1 and experiment.rom_folds=2"):
        robustness.build_cell(cfg, StageCache(captures / "cache"))


def test_a_missing_capture_is_named_before_the_sweep_with_its_synth_command(tmp_path):
    with pytest.raises(
        FileNotFoundError,
        match=r"rom_facing0_natural\.mcap: no rom \(facing0_natural\) capture .*dataset\.facing_spread_deg=0 dataset\.twins=natural",
    ):
        check_captures(CONF_DIR, [*SMOKE, f"data_dir={tmp_path}"], multirun=True)
    write_rom_like_capture(tmp_path / "robustness" / "rom_facing90_natural.mcap", facing_spread_deg=90, twins="natural")
    check_captures(CONF_DIR, [*SMOKE, f"data_dir={tmp_path}", "robustness.setting=facing90_natural"], multirun=True)
    with pytest.raises(FileNotFoundError, match=r"rom_facing30_exact\.mcap"):
        check_captures(CONF_DIR, [*SMOKE, f"data_dir={tmp_path}", "robustness.setting=facing90_natural,facing30_exact"], multirun=True)


@pytest.mark.parametrize(
    ("asked", "sweeps"), [("false", ["table1", "table2", "table2_vox"]), ("true", ["table1", "table2", "table2_vox", "robustness"])]
)
def test_the_main_job_synthesises_the_settings_then_sweeps_the_study_when_asked(asked, sweeps, monkeypatch, tmp_path):
    from mvvbench import report
    from mvvbench.experiments import main_job

    calls: list[str] = []
    monkeypatch.setattr(main_job, "synthesise_datasets", lambda cfg, profile: calls.append("tables' captures"))
    monkeypatch.setattr(
        main_job, "synthesise_robustness_captures", lambda cfg, profile: calls.append(f"captures of {','.join(cfg.robustness.settings)}")
    )
    monkeypatch.setattr(main_job, "run_sweep", lambda table, overrides: calls.append(table))
    monkeypatch.setattr(report, "write_report", lambda *args, **kwargs: calls.append("report"))
    main_job.main(["profile=smoke", f"main_job.robustness={asked}", f"data_dir={tmp_path}", f"tracking_uri=sqlite:///{tmp_path}/m.db"])
    study = ["captures of facing0_natural,facing30_natural,facing90_natural,facing180_natural,facing30_exact,facing180_exact"]
    assert calls == ["tables' captures", *sweeps[:3], *(study if asked == "true" else []), *sweeps[3:], "report"]
