"""``mvvbench run``: the Hydra task function, a thin shell around :func:`run_cell`, and the check
that the captures an experiment reads (and the tracking store) are there before Hydra launches
any job."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from omegaconf import DictConfig

from mvvbench.experiments.runner import run_cell
from mvvbench.experiments.tracking import raise_on_sigterm

if TYPE_CHECKING:
    from hydra.core.override_parser.overrides_parser import OverridesParser

# The overrides that change which captures a run reads; a sweep over any of them is checked value
# by value (other sweeps are checked at their first value: they do not move the captures).
_CAPTURE_KEYS = frozenset(
    {
        "experiment",
        "data_dir",
        "experiment.rom_capture",
        "experiment.ballet_captures",
        "table2_method",
        "table2.method",
        "robustness.setting",
    }
)


def main(cfg: DictConfig) -> dict[str, float]:
    """Run (or reuse) the cell ``cfg`` selects; returns its final metrics."""
    from mvvbench.base import console

    console.configure()  # again: a launcher's job process did not run the CLI's start-up
    raise_on_sigterm()
    result = run_cell(cfg)
    shown = ", ".join(f"{k}={v:.4g}" for k, v in sorted(result.metrics.items()))
    print(f"[mvvbench] run {result.run_id} ({'reused' if result.reused else 'new'}): {shown}")
    return dict(result.metrics)


def required_captures(cfg: DictConfig, methods: Sequence[str], *, all_settings: bool = False) -> dict[str, tuple[Path, list[str]]]:
    """``{dataset: (path, its synth overrides)}`` of the captures the experiment of ``cfg`` reads under
    ``cfg.data_dir`` (``methods``: the Table 2 methods it runs): Table 1 reads ROM; Table 2 and the
    learning curve read Ballet, and ROM too when a method embeds CNN1 descriptors; the robustness study
    the ROM capture of its setting, or of every setting (``all_settings``: the experiment's own sweep).
    No experiment selected: none."""
    from mvvbench.experiments import learning_curve, robustness
    from mvvbench.experiments.table2 import EMBEDDINGS

    data_dir = Path(cfg.data_dir)
    table = cfg.experiment.table
    if table == robustness.TABLE:
        settings = robustness.capture_settings(cfg)
        chosen = settings.values() if all_settings else [robustness.selected_setting(cfg)]
        return {f"rom ({s.name})": (robustness.capture_path(cfg, s.name), robustness.synth_overrides(cfg, s)) for s in chosen}
    needed: dict[str, Path] = {}
    reads_ballet = table in ("table2", learning_curve.TABLE)
    if reads_ballet:
        needed["ballet"] = data_dir / cfg.experiment.ballet_captures
    if table == "table1" or reads_ballet and any(method in EMBEDDINGS for method in methods):
        needed["rom"] = data_dir / cfg.experiment.rom_capture
    return {dataset: (path, []) for dataset, path in needed.items()}


def check_captures(conf_dir: Path, overrides: Sequence[str], *, multirun: bool) -> None:
    """Raise ``FileNotFoundError`` naming the first capture that ``mvvbench run [-m] OVERRIDES``
    needs and that is missing, with the ``mvvbench synth`` command that writes it (and
    ``ConnectionError`` when the tracking server does not answer).

    ``overrides`` are the ``key=value`` ones (no Hydra flags). Called before Hydra launches any job.
    """
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from mvvbench.base.console import require_reachable
    from mvvbench.experiments.common import capture_files

    parser = OverridesParser.create()
    fixed, swept = [], []
    parsed = parser.parse_overrides(list(overrides))
    method_given = any(override.key_or_group in ("table2_method", "table2.method") for override in parsed)
    setting_given = any(override.key_or_group == "robustness.setting" for override in parsed)
    for override in parsed:
        if not override.is_sweep_override():
            fixed.append(override.input_line)
            continue
        values = [f"{override.get_key_element()}={value}" for value in override.sweep_string_iterator()]
        if override.key_or_group in _CAPTURE_KEYS:
            swept.append(values)
        else:
            fixed.append(values[0])
    with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3"):
        for combination in itertools.product(*swept):
            cfg = compose("run", overrides=[*fixed, *combination], return_hydra_config=multirun)
            require_reachable(str(cfg.tracking_uri))
            methods = [str(cfg.table2.method)] if method_given or not multirun else _swept_methods(cfg, parser)
            for dataset, (path, synth) in required_captures(cfg, methods, all_settings=multirun and not setting_given).items():
                try:
                    capture_files(path)
                except FileNotFoundError:
                    command = " ".join([f"mvvbench synth dataset={dataset.split()[0]} profile={cfg.profile_name} output={path}", *synth])
                    raise FileNotFoundError(
                        f"{path}: no {dataset} capture there (experiment {cfg.experiment.table} reads it from "
                        f"data_dir={cfg.data_dir}); write it with `{command}`, or run the main job `mvvbench`"
                    ) from None


def _swept_methods(cfg: DictConfig, parser: OverridesParser) -> list[str]:
    """The Table 2 methods a sweep covers: the experiment's ``table2_method`` axis (upper-cased, as
    ``table2.method`` has them), if it has one."""
    params = cfg.hydra.sweeper.get("params") or {}
    axis = params.get("table2_method")
    if axis is None:
        return [str(cfg.table2.method)]
    (override,) = parser.parse_overrides([f"table2_method={axis}"])
    values = list(override.sweep_string_iterator()) if override.is_sweep_override() else [str(override.value())]
    return [value.upper() for value in values]
