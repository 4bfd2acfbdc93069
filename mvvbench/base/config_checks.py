"""Config values checked against their allowed ranges, before any work: the rules are
``conf/checks.yaml``, one line per key.

Hydra and OmegaConf check a config's shape (a key that does not exist, a group option that is
not there); this checks its values. :func:`check` takes a composed config and raises
:class:`ConfigValueError` at the first value a rule refuses, in one line that names the key, the
value and what the key accepts (``train.epochs = -1: must be an integer >= 1``). A rule applies
wherever its key is in the config, so one table serves every subcommand. :func:`check_overrides`
checks what a command line asks for before Hydra launches anything: each swept value of a
``-m`` sweep too, by its rule where the key has one, else by composing it.

The CLI calls both (``mvvbench.cli``): :func:`check_overrides` on the command line, :func:`check`
first in every job, so that a sweep's cells (the experiment's own sweep included) are checked.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import yaml
from omegaconf import DictConfig, ListConfig, OmegaConf

from mvvbench.base.paths import CONF_DIR

RULES_FILE = CONF_DIR / "checks.yaml"
_ABSENT = object()
_TYPES = {"int": "an integer", "number": "a number", "bool": "true or false"}


class ConfigValueError(ValueError):
    """A config value its rule refuses; the message is ``key = value: must be ...``."""


@dataclass(frozen=True)
class Rule:
    """What one config key accepts (``conf/checks.yaml`` documents the fields).

    ``type`` (``int``, ``number``, ``bool``) with bounds ``min``/``max`` (inclusive) and
    ``above``/``below`` (exclusive), or a list of choices ``one_of``, or ``group``: the name of a
    config group whose options are the choices. ``also``: values accepted besides (``auto``,
    null). ``each``: the value is a list (``length`` items, when given) and every item obeys the rule.
    """

    key: str
    type: str | None = None
    min: float | None = None
    max: float | None = None
    above: float | None = None
    below: float | None = None
    one_of: tuple[Any, ...] = ()
    group: str | None = None
    also: tuple[Any, ...] = ()
    each: bool = False
    length: int | None = None

    @property
    def choices(self) -> tuple[Any, ...]:
        """``one_of``, or the options of ``group`` (its YAML files' stems, sorted)."""
        if self.group is None:
            return self.one_of
        return tuple(sorted(path.stem for path in (CONF_DIR / self.group).glob("*.yaml")))

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` (a plain Python value: OmegaConf containers converted) is allowed."""
        if any(_same(value, allowed) for allowed in self.also):
            return True
        if not self.each:
            return self._accepts_item(value)
        if not isinstance(value, list) or self.length is not None and len(value) != self.length:
            return False
        return all(self._accepts_item(item) for item in value)

    def _accepts_item(self, value: Any) -> bool:
        if self.type is None:
            return any(_same(value, choice) for choice in self.choices)
        if self.type == "bool":
            return isinstance(value, bool)
        if isinstance(value, bool) or not isinstance(value, int if self.type == "int" else (int, float)):
            return False
        if not math.isfinite(value):
            return False
        return (
            (self.min is None or value >= self.min)
            and (self.max is None or value <= self.max)
            and (self.above is None or value > self.above)
            and (self.below is None or value < self.below)
        )

    def describe(self) -> str:
        """What the key accepts, after "must be": ``null or an integer >= 1``, ``auto, null or a number in [0, 1)``."""
        if self.type is None:
            text = f"one of {', '.join(map(_show, self.choices))}"
        else:
            text = _TYPES[self.type] + self._bounds()
        if self.each:
            count = f"{self.length} " if self.length is not None else ""
            text = f"a list of {count}items, each {text}"
        options = [*map(_show, self.also), text]
        return " or ".join([", ".join(options[:-1]), options[-1]]) if len(options) > 1 else text

    def _bounds(self) -> str:
        low = ("[", self.min) if self.min is not None else ("(", self.above) if self.above is not None else None
        high = (self.max, "]") if self.max is not None else (self.below, ")") if self.below is not None else None
        if low and high:
            return f" in {low[0]}{_show(low[1])}, {_show(high[0])}{high[1]}"
        if low:
            return f" {'>=' if low[0] == '[' else '>'} {_show(low[1])}"
        if high:
            return f" {'<=' if high[1] == ']' else '<'} {_show(high[0])}"
        return ""

    def check(self, value: Any) -> None:
        """Raise :class:`ConfigValueError` when ``value`` is not allowed."""
        if not self.accepts(value):
            raise ConfigValueError(f"{self.key} = {_show(value)}: must be {self.describe()}")


def _same(value: Any, allowed: Any) -> bool:
    """Equal and of the same type (``True`` is not ``1``, ``"1"`` is not ``1``)."""
    return type(value) is type(allowed) and value == allowed


def _show(value: Any) -> str:
    """A value as it is written on the command line: ``null``, ``true``, ``[32, 64]``, ``abc``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list):
        return f"[{', '.join(map(_show, value))}]"
    return str(value)


@functools.cache
def load_rules(path: Path = RULES_FILE) -> dict[str, Rule]:
    """The rules of ``path`` (``conf/checks.yaml``), by key, in file order."""
    table = yaml.safe_load(path.read_text()) or {}
    known = {f.name for f in fields(Rule)} - {"key"}
    rules = {}
    for key, spec in table.items():
        spec = {("also" if name == "or" else name): value for name, value in dict(spec).items()}
        unknown = sorted(set(spec) - known)
        if unknown:
            raise ValueError(f"{path}: rule {key}: unknown fields {unknown}")
        for name in ("one_of", "also"):
            if name in spec:
                spec[name] = tuple(spec[name])
        rules[key] = Rule(key, **spec)
    return rules


def _value(cfg: DictConfig, key: str) -> Any:
    """``cfg``'s value at ``key``, resolved and as plain Python; ``_ABSENT`` when the key is not there
    (or is mandatory and still unset, ``???``)."""
    value = OmegaConf.select(cfg, key, default=_ABSENT, throw_on_missing=False)
    if isinstance(value, (DictConfig, ListConfig)):
        return OmegaConf.to_container(value, resolve=True)
    return value


def check(cfg: DictConfig) -> None:
    """Raise :class:`ConfigValueError` at the first value of ``cfg`` that its rule refuses."""
    for key, rule in load_rules().items():
        value = _value(cfg, key)
        if value is not _ABSENT:
            rule.check(value)


def check_overrides(config_name: str, overrides: Sequence[str]) -> None:
    """Check the config ``mvvbench CMD OVERRIDES`` composes (``overrides``: ``key=value`` ones, no
    Hydra flags) and, for a ``-m`` sweep, every swept value: a key with a rule by its rule (a
    ``range(0,100)`` costs nothing), another sweep (a group, an interpolation) by composing each value."""
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import ValueType

    listed_sweeps = (ValueType.CHOICE_SWEEP, ValueType.SIMPLE_CHOICE_SWEEP, ValueType.RANGE_SWEEP)
    rules = load_rules()
    fixed: list[str] = []
    one_at_a_time: list[str] = []
    for override in OverridesParser.create().parse_overrides(list(overrides)):
        if not override.is_sweep_override():
            fixed.append(override.input_line)
            continue
        if override.value_type not in listed_sweeps:  # a glob, an interval: its cells are checked as they run
            continue
        rule = rules.get(override.key_or_group)
        values = list(override.sweep_iterator())
        if rule is not None and not any(isinstance(value, str) and "${" in value for value in values):
            for value in values:
                rule.check(value)
        else:
            key = override.get_key_element()
            one_at_a_time += [f"{key}={value}" for value in override.sweep_string_iterator()]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for extra in [[], *([value] for value in one_at_a_time)]:
            check(compose(config_name, overrides=[*fixed, *extra]))
