"""The robustness study: Table 1's rows and the information ladder over ROM captures that differ in
two choices of the synthetic studio, how widely the performers face (``dataset.facing_spread_deg``)
and whether left/right twin poses are exact mirror images (``dataset.twins``).

Each capture setting (``robustness.settings``: name -> facing spread and twins) is one ROM capture,
``experiment.classification_capture`` with ``robustness.setting`` set to its name (``conf/experiment/robustness.yaml``:
``<data_dir>/robustness/rom_<name>.mcap``; the main job synthesises them, :func:`synth_overrides`).
A cell is the Table 1 cell (``table1.build_cell``) on that capture, filed under the table
``robustness`` (its own MLflow experiment, so Table 1's report, ladder and findings never select it),
with the setting as params ``setting``, ``facing_spread_deg`` and ``twins``. The capture's own metadata
must say it was made with that setting, so a stale file is refused rather than reported under a
setting it does not have.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from mvvbench.base.config_checks import ConfigValueError, load_rules
from mvvbench.base.content_store import StageCache
from mvvbench.experiments import table1
from mvvbench.experiments.runner import Cell

TABLE = "robustness"


@dataclass(frozen=True)
class CaptureSetting:
    """How one ROM capture of the study is synthesised (``conf/dataset/rom.yaml``).

    Attributes:
        name: the key in ``robustness.settings`` (``facing90_natural``).
        facing_spread_deg: degrees in [0, 180]: each frame's yaw is uniform in +-this about the front.
        twins: ``natural`` (left/right variants as performers make them) | ``exact`` (exact mirror images).
    """

    name: str
    facing_spread_deg: float
    twins: str

    def __post_init__(self) -> None:
        """Check both values by the dataset's own rules (``conf/checks.yaml``), naming the setting."""
        for field, value in (("facing_spread_deg", self.facing_spread_deg), ("twins", self.twins)):
            rule = load_rules()[f"dataset.{field}"]
            if not rule.accepts(value):
                raise ConfigValueError(f"robustness.settings.{self.name}.{field} = {value}: must be {rule.describe()}")

    def synth_overrides(self) -> list[str]:
        """The ``mvvbench synth dataset=rom`` overrides that make this setting's capture."""
        return [f"dataset.facing_spread_deg={self.facing_spread_deg:g}", f"dataset.twins={self.twins}"]


def capture_settings(cfg: DictConfig) -> dict[str, CaptureSetting]:
    """``robustness.settings`` as name -> :class:`CaptureSetting`, in the config's order. Two names for
    one setting are refused: their captures, and so their cells, would be one (a cell is found again by
    its digest, and would be reported under the first name)."""
    settings, names = {}, {}
    for name, node in cfg.robustness.settings.items():
        setting = CaptureSetting(str(name), float(node.facing_spread_deg), str(node.twins))
        same = names.setdefault((setting.facing_spread_deg, setting.twins), setting.name)
        if same != setting.name:
            raise ValueError(f"robustness.settings: {same} and {setting.name} are the same setting ({setting.synth_overrides()})")
        settings[setting.name] = setting
    return settings


def selected_setting(cfg: DictConfig) -> CaptureSetting:
    """The setting ``robustness.setting`` names."""
    settings = capture_settings(cfg)
    name = cfg.robustness.setting
    if name not in settings:
        raise ValueError(f"robustness.setting={name!r} is not a key of robustness.settings {sorted(settings)}")
    return settings[str(name)]


def capture_path(cfg: DictConfig, name: str) -> Path:
    """``data_dir / experiment.classification_capture`` as a cell of setting ``name`` reads it."""
    job = cfg.copy()
    OmegaConf.update(job, "robustness.setting", name, merge=False)
    return Path(job.data_dir) / job.experiment.classification_capture


def synth_overrides(cfg: DictConfig, setting: CaptureSetting) -> list[str]:
    """``mvvbench synth dataset=rom`` overrides for ``setting``'s capture at the study's ROM size (``robustness.rom``)."""
    size = cfg.robustness.rom
    return [*setting.synth_overrides(), f"studio.rom.performers={int(size.performers)}", f"studio.rom.repetitions={int(size.repetitions)}"]


def check_capture(path: Path, setting: CaptureSetting) -> None:
    """Raise ``ValueError`` when the capture at ``path`` was not synthesised with ``setting`` (its
    metadata's ``facing_spread_deg`` and ``twins``)."""
    from mvvbench.capture.reader import open_capture

    with open_capture(path) as capture:
        extra = capture.metadata.extra
    recorded = (extra.get("facing_spread_deg"), extra.get("twins"))
    expected = (f"{setting.facing_spread_deg:g}", setting.twins)
    if recorded != expected:
        raise ValueError(
            f"{path}: synthesised with facing_spread_deg={recorded[0]}, twins={recorded[1]}, but robustness setting "
            f"{setting.name} is facing_spread_deg={expected[0]}, twins={expected[1]}; write it again with "
            f"`mvvbench synth dataset=rom output={path} {' '.join(setting.synth_overrides())}` or run the main job"
        )


def build_cell(cfg: DictConfig, cache: StageCache) -> Cell:
    """The Table 1 cell ``cfg.table1`` selects, on the capture of setting ``robustness.setting``."""
    setting = selected_setting(cfg)
    folds, rom_folds = int(cfg.robustness.folds), int(cfg.experiment.rom_folds)
    if not 1 <= folds <= rom_folds:
        raise ValueError(f"robustness.folds={folds} must be between 1 and experiment.rom_folds={rom_folds} (it runs the first ones)")
    check_capture(Path(cfg.data_dir) / cfg.experiment.classification_capture, setting)
    cell = table1.build_cell(cfg, cache)
    params = {**cell.params, "setting": setting.name, "facing_spread_deg": setting.facing_spread_deg, "twins": setting.twins}
    return dataclasses.replace(cell, table=TABLE, params=params)
