"""Content-addressed store of stage outputs.

A stage output is a directory ``<root>/objects/<stage>/<digest>/`` whose key ``digest`` is a
SHA-256 of the stage's name, its code version, its config subset and its inputs' digests, so
the same inputs give the same key and a changed input gives a new one. Writes are atomic: a
stage fills a fresh temporary directory under ``<root>/tmp/`` and the directory is renamed into
place only when the stage returned; a stage that raises leaves nothing behind (never a cached
failure). One lock file per key (``<root>/locks/<stage>-<digest>.lock``) serialises workers that
want the same output, so two processes never compute it at once. Training stages also get a
checkpoint directory ``<root>/checkpoints/<stage>/<digest>/`` that survives a crash (it is
outside the temporary directory), so a rerun resumes from the last checkpoint; it is removed
once the output is in place.

Every hit and every computation is appended to ``<root>/events.jsonl`` (one JSON object per
line), which tells tests and users what a run actually computed.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from filelock import FileLock

MANIFEST = "stage.json"


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: equal values give equal text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def stage_digest(stage: str, version: str, config: Mapping[str, Any], inputs: Mapping[str, str]) -> str:
    """Hex SHA-256 key of a stage: its name, code version, config subset and input digests."""
    payload = canonical_json({"stage": stage, "version": version, "config": dict(config), "inputs": dict(inputs)})
    return hashlib.sha256(payload.encode()).hexdigest()


@dataclass(frozen=True)
class StageOutput:
    """A cached stage output: ``path`` is its directory, ``digest`` its key, ``computed``
    whether this call computed it (False: served from the store)."""

    stage: str
    digest: str
    path: Path
    computed: bool


@dataclass(frozen=True)
class StageWork:
    """Where a running stage writes: ``out_dir`` (temporary, renamed into the store on
    success) and ``checkpoint_dir`` (persistent across crashes, keyed by the stage digest)."""

    out_dir: Path
    checkpoint_dir: Path


class StageCache:
    """The store under ``root``; see the module docstring for its layout."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root).expanduser().resolve()
        for sub in ("objects", "tmp", "locks", "checkpoints"):
            (self.root / sub).mkdir(parents=True, exist_ok=True)

    def object_path(self, stage: str, digest: str) -> Path:
        return self.root / "objects" / stage / digest

    def checkpoint_dir(self, stage: str, digest: str) -> Path:
        return self.root / "checkpoints" / stage / digest

    def lock(self, name: str) -> FileLock:
        """An inter-process lock named ``name`` (a file under ``locks/``); released on exit."""
        return FileLock(str(self.root / "locks" / f"{name}.lock"))

    def has(self, stage: str, digest: str) -> bool:
        return (self.object_path(stage, digest) / MANIFEST).is_file()

    def get_or_compute(
        self,
        stage: str,
        digest: str,
        compute: Callable[[StageWork], Mapping[str, Any] | None],
        *,
        describe: Mapping[str, Any] | None = None,
    ) -> StageOutput:
        """Return the stage's output directory, computing it once if the store lacks it.

        Args:
            stage: stage name, a folder under ``objects/``.
            digest: the stage key from :func:`stage_digest`.
            compute: fills ``work.out_dir``; may return a JSON-able summary that is kept in the
                manifest. If it raises, nothing is stored and the exception propagates.
            describe: JSON-able description (config subset, inputs) kept in the manifest.
        """
        final = self.object_path(stage, digest)
        if self.has(stage, digest):
            self._event("hit", stage, digest)
            return StageOutput(stage, digest, final, computed=False)
        with self.lock(f"{stage}-{digest}"):
            if self.has(stage, digest):  # another worker finished it while we waited
                self._event("hit", stage, digest)
                return StageOutput(stage, digest, final, computed=False)
            tmp = self.root / "tmp" / f"{stage}-{digest[:16]}-{uuid.uuid4().hex[:8]}"
            tmp.mkdir(parents=True)
            checkpoints = self.checkpoint_dir(stage, digest)
            checkpoints.mkdir(parents=True, exist_ok=True)
            started = time.time()
            try:
                summary = compute(StageWork(out_dir=tmp, checkpoint_dir=checkpoints))
                manifest = {
                    "stage": stage,
                    "digest": digest,
                    "describe": dict(describe or {}),
                    "summary": dict(summary or {}),
                    "seconds": round(time.time() - started, 3),
                    "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                }
                (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, default=str))
                final.parent.mkdir(parents=True, exist_ok=True)
                if final.exists():  # a stale partial directory from a foreign writer
                    shutil.rmtree(final)
                os.replace(tmp, final)
            except BaseException:
                shutil.rmtree(tmp, ignore_errors=True)
                self._event("failed", stage, digest)
                raise
            shutil.rmtree(checkpoints, ignore_errors=True)
            self._event("computed", stage, digest)
            return StageOutput(stage, digest, final, computed=True)

    def manifest(self, stage: str, digest: str) -> dict[str, Any]:
        """The manifest of a stored output (``stage``, ``digest``, ``describe``, ``summary``)."""
        path = self.object_path(stage, digest) / MANIFEST
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no stored output for stage {stage!r} digest {digest}")
        return json.loads(path.read_text())

    def events(self) -> list[dict[str, Any]]:
        """All recorded events, oldest first: dicts with ``event``, ``stage``, ``digest``, ``pid``."""
        path = self.root / "events.jsonl"
        if not path.is_file():
            return []
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]

    def _event(self, event: str, stage: str, digest: str) -> None:
        line = canonical_json({"event": event, "stage": stage, "digest": digest, "pid": os.getpid(), "t": time.time()})
        # One short O_APPEND write per event: concurrent workers never interleave within a line.
        fd = os.open(self.root / "events.jsonl", os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, (line + "\n").encode())
        finally:
            os.close(fd)
