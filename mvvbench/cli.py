"""The ``mvvbench`` command: one entry point, subcommands, Hydra overrides after them.

Imports are lazy so that ``mvvbench --help`` answers at once.
"""

from __future__ import annotations

import importlib
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from mvvbench.paths import CONF_DIR


@dataclass(frozen=True)
class Subcommand:
    """A subcommand: ``target`` is ``module:function``; Hydra-driven ones name their config."""

    target: str
    summary: str
    config: str | None = None
    positionals: tuple[str, ...] = ()
    plain_output: bool = True  # run in the current directory, no Hydra output folder


SUBCOMMANDS: dict[str, Subcommand] = {
    "synth": Subcommand(
        "mvvbench.studio.cli:main",
        "synthesise a capture: dataset=rom|ballet profile=smoke|quick|study|paper output=PATH",
        config="synth",
    ),
    "import": Subcommand(
        "mvvbench.capture.importers.cli:main",
        "import real footage (videos or image folders + calibration + BVH) into the MCAP format",
        config="import",
    ),
    "info": Subcommand("mvvbench.capture.info:main", "print a capture's summary and validation: info PATH"),
    "features": Subcommand(
        "mvvbench.volume.cli:main",
        "spherical histograms of a whole capture: features CAPTURE output=PATH [overrides]",
        config="features",
        positionals=("capture",),
    ),
    "run": Subcommand(
        "mvvbench.experiments.cli:main",
        "run an experiment: run experiment=table1|table2 [-m for its whole sweep]",
        config="run",
        plain_output=False,
    ),
    "report": Subcommand(
        "mvvbench.report.cli:main",
        "write reports/ (tables, figures) from the tracked runs: report [TRACKING_URI]",
        config="report",
        positionals=("tracking_uri",),
    ),
}
MAIN_JOB = "mvvbench.experiments.main_job:main"


def usage() -> str:
    width = max(map(len, SUBCOMMANDS))
    lines = [
        "usage: mvvbench [SUBCOMMAND] [ARGS] [key=value ...]",
        "",
        "With no subcommand: the main job (synthesise the quick-profile datasets, run Table 1 and",
        "Table 2, write reports/, log to sqlite:///mlflow.db).",
        "",
        "subcommands:",
    ]
    lines += [f"  {name:<{width}}  {sub.summary}" for name, sub in SUBCOMMANDS.items()]
    lines += ["", f"Configuration: {CONF_DIR} (Hydra; `mvvbench SUBCOMMAND --cfg job` prints it)."]
    return "\n".join(lines)


def _load(target: str):
    module, _, function = target.partition(":")
    return getattr(importlib.import_module(module), function)


# Hydra's flags that take the next argument as their value.
_HYDRA_VALUE_FLAGS = frozenset({"--cfg", "-c", "--package", "-p", "--config-path", "-cp", "--config-name", "-cn",
                                "--config-dir", "-cd", "--info", "-i", "--experimental-rerun"})


def _as_overrides(sub: Subcommand, args: list[str]) -> list[str]:
    """Turn positional arguments into ``name=value`` overrides, leaving Hydra's flags and their values alone."""
    overrides, names = [], list(sub.positionals)
    takes_value = False
    for arg in args:
        if takes_value:
            takes_value = False
        elif arg.startswith("-"):
            takes_value = arg in _HYDRA_VALUE_FLAGS
        elif names and "=" not in arg:
            arg = f"{names.pop(0)}={arg}"
        overrides.append(arg)
    return overrides


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else list(argv)
    if not args:
        _load(MAIN_JOB)()
        return
    if args[0] in ("-h", "--help", "help"):
        print(usage())
        return
    name, rest = args[0], args[1:]
    sub = SUBCOMMANDS.get(name)
    if sub is None:
        print(f"mvvbench: unknown subcommand {name!r}\n\n{usage()}", file=sys.stderr)
        raise SystemExit(2)
    function = _load(sub.target)
    if sub.config is None:
        function(rest)
        return
    import hydra

    overrides = _as_overrides(sub, rest)
    if sub.plain_output:
        overrides = ["hydra.run.dir=.", "hydra.output_subdir=null", "hydra/job_logging=stdout", *overrides]
    sys.argv = [f"mvvbench {name}", *overrides]
    hydra.main(config_path=str(CONF_DIR), config_name=sub.config, version_base="1.3")(function)()


if __name__ == "__main__":
    main()
