"""Stages as a lazy graph: each knows its key before anything runs, and runs at most once.

A :class:`Stage` is a named step with a code version, a JSON-able config subset, named inputs
(other stages or :class:`Dataset` files) and a ``compute`` function. Its :attr:`Stage.digest`
chains its config with its inputs' digests, so a cell's digest (the digest of its last stage) is
known up front and names the cell in MLflow. :class:`Pipeline` resolves a stage: inputs first,
then the :class:`~mvvbench.base.content_store.StageCache` serves or computes it. Stages whose
owner caches its own output (feature extraction caches by capture digest and representation)
are ``stored=False``: their compute returns the owner's path, recorded but not copied.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mvvbench.base.content_store import StageCache, StageWork, file_digest, stage_digest

# file_digest lives with the store (it digests its entries alike); datasets are digested from here.
__all__ = ["Dataset", "Pipeline", "Resolution", "Stage", "StageInputs", "combined_digest", "file_digest"]


@dataclass(frozen=True)
class Dataset:
    """A captured dataset file: ``name`` (e.g. ``rom``), absolute ``path``, content ``digest``."""

    name: str
    path: Path
    digest: str


@dataclass(frozen=True)
class StageInputs:
    """What a running stage sees: its config subset, its inputs' paths and its work folders."""

    config: Mapping[str, Any]
    paths: Mapping[str, Path]
    work: StageWork
    logger: Any  # a Lightning logger for training stages (None outside a tracked cell)


@dataclass(eq=False)
class Stage:
    """One step of a cell's pipeline; see the module docstring.

    ``compute`` sees ``config`` merged with ``display`` (settings that do not change the output).

    ``compute(inputs)`` writes into ``inputs.work.out_dir`` and may return a JSON-able summary
    (kept in the store's manifest); for ``stored=False`` it returns the owner's output path.
    """

    name: str
    version: str
    config: Mapping[str, Any]
    inputs: Mapping[str, Stage | Dataset]
    compute: Callable[[StageInputs], Any]
    stored: bool = True
    trains: bool = False  # a training stage: gets the logger and a checkpoint folder
    display: Mapping[str, Any] = field(default_factory=dict)  # given to compute, not in the key (progress bars)

    @functools.cached_property
    def digest(self) -> str:
        return stage_digest(
            self.name,
            self.version,
            self.config,
            {key: value.digest for key, value in sorted(self.inputs.items())},
        )


def combined_digest(*parts: str) -> str:
    """One hex digest for an ordered tuple of digests and labels."""
    return hashlib.sha256("\x1f".join(parts).encode()).hexdigest()


@dataclass(frozen=True)
class Resolution:
    """How a pipeline obtained a stage: ``computed`` here or reused from the store;
    ``stored`` False for stages whose owner caches them (then ``computed`` is unknown, False)."""

    stage: str
    digest: str
    path: Path
    computed: bool
    stored: bool
    trains: bool


@dataclass
class Pipeline:
    """Resolves stages against ``cache``; ``logger()`` makes the logger of training stages.

    ``resolutions`` lists every stage this pipeline resolved, in order, so a cell can tag its
    run with what it computed and what it reused.
    """

    cache: StageCache
    logger: Callable[[], Any] | None = None
    resolutions: list[Resolution] = field(default_factory=list)
    _done: dict[str, Path] = field(default_factory=dict)

    def path(self, node: Stage | Dataset) -> Path:
        """The output folder of ``node`` (the file itself for a :class:`Dataset`)."""
        if isinstance(node, Dataset):
            return node.path
        key = f"{node.name}:{node.digest}"
        if key in self._done:
            return self._done[key]
        paths = {name: self.path(value) for name, value in node.inputs.items()}
        if node.stored:
            output = self.cache.get_or_compute(
                node.name,
                node.digest,
                lambda work: node.compute(
                    StageInputs({**node.config, **node.display}, paths, work, self.logger() if node.trains and self.logger else None)
                ),
                describe={"config": dict(node.config), "inputs": {k: v.digest for k, v in node.inputs.items()}},
            )
            path, computed = output.path, output.computed
        else:
            work = StageWork(out_dir=self.cache.root / "external", checkpoint_dir=self.cache.root / "external")
            path, computed = Path(node.compute(StageInputs({**node.config, **node.display}, paths, work, None))), False
        self.resolutions.append(Resolution(node.name, node.digest, path, computed, node.stored, node.trains))
        self._done[key] = path
        return path

    def computed_stages(self) -> list[str]:
        """Names of stored stages this pipeline computed (not served from the store)."""
        return [r.stage for r in self.resolutions if r.stored and r.computed]
