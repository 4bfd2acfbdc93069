"""Config folders of method plug-ins, put on Hydra's search path for every command.

A plug-in is a package outside mvvbench with its own config groups (``table2_method/foo.yaml``,
``table1_row/bar.yaml``, ...) beside its modules. It is found two ways (``docs/extending.md``):

- installed, by declaring its config package under the entry-point group ``mvvbench.conf``
  (``[project.entry-points."mvvbench.conf"] foo = "foo_methods.conf"``): every command adds
  ``pkg://foo_methods.conf`` to the search path;
- on the command line, with Hydra's own ``hydra.searchpath=[file:///path/to/conf]``.

The packaged config stays first on the path: a plug-in adds options, it cannot replace one.
This module imports nothing heavy: the CLI calls it before deciding what to load.
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib.metadata import entry_points

ENTRY_POINT_GROUP = "mvvbench.conf"
_SEARCH_PATH_KEY = "hydra.searchpath"


def installed_search_path() -> list[str]:
    """``pkg://<module>`` of every installed plug-in's config package, sorted by entry-point name."""
    found = sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda entry: entry.name)
    return [f"pkg://{entry.value.strip()}" for entry in found]


def with_plugin_search_path(overrides: Sequence[str]) -> list[str]:
    """``overrides`` with the installed plug-ins' config packages added to ``hydra.searchpath`` (after
    any the command line names); unchanged when none is installed."""
    installed = installed_search_path()
    if not installed:
        return list(overrides)
    given: list[str] = []
    rest = []
    for override in overrides:
        key, _, value = override.partition("=")
        if key.lstrip("+") == _SEARCH_PATH_KEY:
            given = _listed(value, override)
        else:
            rest.append(override)
    paths = given + [path for path in installed if path not in given]
    return [*rest, f"{_SEARCH_PATH_KEY}=[{','.join(paths)}]"]


def _listed(value: str, override: str) -> list[str]:
    """The entries of a ``hydra.searchpath=[a,b]`` override's value."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    (parsed,) = OverridesParser.create().parse_overrides([f"{_SEARCH_PATH_KEY}={value}"])
    listed = parsed.value()
    if not isinstance(listed, list):
        raise ValueError(f"{override}: hydra.searchpath must be a list, e.g. hydra.searchpath=[file:///path/to/conf]")
    return [str(item) for item in listed]
