"""Where the per-frame work of synthesis and feature extraction runs: this machine or a Ray cluster.

Both stages hand out independent tasks (a few frames each) to workers that build their state once
(an initializer: the studio, or the capture and its front end) and return results in task order,
so the output is byte-identical whatever runs them. ``worker_pool`` gives either executor the
interface of ``multiprocessing.Pool`` that the stages use (``imap``, ``terminate``, ``join``):

- ``local``: a spawn pool on this machine. Spawn, not fork: a child forked from a process whose
  OpenCV thread pool has run can deadlock.
- ``ray``: one Ray actor per worker (one CPU each). ``ray.address`` null starts a cluster of
  ``ray.num_cpus`` CPUs on this machine's loopback for the call and shuts it down after; an
  address (``host:port``, ``auto``, ``ray://...``) joins an existing cluster, whose nodes need
  this package installed. A driver already connected to Ray (``ray.is_initialized()``) is used
  as it is. Ray is imported only here, and only for ``executor: ray``.

Config (``synth.yaml`` and ``features.yaml``): ``executor: local | ray``, ``ray: {address,
num_cpus}``; see docs/scale_out.md.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.pool
import os
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

EXECUTORS = ("local", "ray")
# Tasks handed to Ray ahead of the one awaited, per actor: keeps every actor busy without
# piling up results in the object store while the caller writes them out in order.
_TASKS_AHEAD_PER_WORKER = 2


@dataclass(frozen=True)
class Executor:
    """``kind``: local | ray; ``address``: a Ray cluster's (None: start one); ``num_cpus``: that local cluster's CPUs (None: all)."""

    kind: str = "local"
    address: str | None = None
    num_cpus: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            raise ValueError(f"executor must be one of {'|'.join(EXECUTORS)}, got {self.kind!r}")
        if self.num_cpus is not None and self.num_cpus < 1:
            raise ValueError(f"ray.num_cpus must be null or >= 1, got {self.num_cpus}")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> Executor:
        """From a stage config's ``executor`` and ``ray`` keys (both optional: local)."""
        ray = cfg.get("ray") or {}
        num_cpus = ray.get("num_cpus")
        return cls(str(cfg.get("executor", "local")), ray.get("address"), None if num_cpus is None else int(num_cpus))


LOCAL = Executor()


class Pool(Protocol):
    """The part of ``multiprocessing.pool.Pool`` the stages use, and ``size``: the workers it runs."""

    size: int

    def imap(self, func: Callable[[Any], Any], iterable: Iterable[Any]) -> Iterator[Any]: ...

    def terminate(self) -> None: ...

    def join(self) -> None: ...


def worker_pool(executor: Executor, processes: int, initializer: Callable[..., None], initargs: tuple[Any, ...]) -> Pool:
    """``processes`` workers, each running ``initializer(*initargs)`` once; on Ray at most one per cluster CPU."""
    if processes < 1:
        raise ValueError(f"a worker pool needs at least one process, got {processes}")
    if executor.kind == "ray":
        return RayPool(executor, processes, initializer, initargs)
    return LocalPool(processes, initializer, initargs, context=multiprocessing.get_context("spawn"))


class LocalPool(multiprocessing.pool.Pool):
    """A process pool on this machine."""

    @property
    def size(self) -> int:
        return self._processes


class _Worker:
    """A Ray actor: the initializer's per-process state, then one task at a time."""

    def __init__(self, initializer: Callable[..., None], initargs: tuple[Any, ...]) -> None:
        initializer(*initargs)

    def run(self, func: Callable[[Any], Any], item: Any) -> Any:
        return func(item)


class RayPool:
    """Ray actors behind ``imap``: results in input order, a bounded number of tasks in flight."""

    def __init__(self, executor: Executor, processes: int, initializer: Callable[..., None], initargs: tuple[Any, ...]) -> None:
        import ray
        from ray.util import ActorPool

        self._actors: list[Any] = []
        self._started = False
        if not ray.is_initialized():
            if executor.address is None:
                os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # a throwaway cluster reports nothing
                # "local": a new cluster even when another one runs on this machine.
                ray.init(
                    address="local",
                    num_cpus=executor.num_cpus or os.cpu_count() or 1,
                    _node_ip_address="127.0.0.1",
                    include_dashboard=False,
                    log_to_driver=False,
                )
            else:
                ray.init(address=executor.address, include_dashboard=False, log_to_driver=False)
            self._started = True
        try:
            cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
            self.size = min(processes, cpus)  # an actor beyond the cluster's CPUs would never start
            shared = ray.put(initargs)  # once in the object store, not once per actor
            actor = ray.remote(num_cpus=1)(_Worker)
            self._actors = [actor.remote(initializer, shared) for _ in range(self.size)]
            self._pool = ActorPool(self._actors)
        except BaseException:
            self.terminate()
            raise

    def imap(self, func: Callable[[Any], Any], iterable: Iterable[Any]) -> Iterator[Any]:
        """``func(item)`` for each item, in order (``Pool.imap``)."""
        in_flight, ahead = 0, _TASKS_AHEAD_PER_WORKER * self.size
        for item in iterable:
            self._pool.submit(lambda worker, value: worker.run.remote(func, value), item)
            in_flight += 1
            if in_flight > ahead:
                in_flight -= 1
                yield self._pool.get_next()
        while self._pool.has_next():
            yield self._pool.get_next()

    def terminate(self) -> None:
        """End the actors, and the cluster or connection this pool started."""
        import ray

        for actor in self._actors:
            ray.kill(actor)
        self._actors = []
        if self._started:
            ray.shutdown()
            self._started = False

    def join(self) -> None:
        """Nothing to wait for after ``terminate`` (``Pool.join``)."""
