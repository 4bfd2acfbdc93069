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

An entry's manifest ``stage.json`` records the SHA-256 of the entry's content (every other file
in it, :func:`file_digest`), and an entry is verified against it before it is served: a torn or
edited entry (or one written before entries recorded their digest) is reported in one warning
line and recomputed, never used. A temporary directory records the process that fills it
(:mod:`~mvvbench.base.owner`); :meth:`StageCache.remove_abandoned` removes those whose
process is gone (a worker killed outright cannot remove its own).

Every hit and every computation is appended to ``<root>/events.jsonl`` (one JSON object per
line), which tells tests and users what a run actually computed.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import time
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from filelock import FileLock

from mvvbench.base import owner

MANIFEST = "stage.json"


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: equal values give equal text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def stage_digest(stage: str, version: str, config: Mapping[str, Any], inputs: Mapping[str, str]) -> str:
    """Hex SHA-256 key of a stage: its name, code version, config subset and input digests."""
    payload = canonical_json({"stage": stage, "version": version, "config": dict(config), "inputs": dict(inputs)})
    return hashlib.sha256(payload.encode()).hexdigest()


def _digest_files(root: Path, files: list[Path], chunk_bytes: int = 1 << 22) -> str:
    sha = hashlib.sha256()
    for file in files:
        if root.is_dir():
            sha.update(str(file.relative_to(root)).encode() + b"\0")
        with open(file, "rb") as stream:
            while block := stream.read(chunk_bytes):
                sha.update(block)
    return sha.hexdigest()


def _files(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*") if p.is_file()) if root.is_dir() else [root]


def file_digest(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes (a directory: of its files' relative names and bytes, sorted)."""
    root = Path(path)
    files = _files(root)
    if not files or not root.exists():
        raise FileNotFoundError(f"{root}: no file to digest")
    return _digest_files(root, files)


def content_digest(entry: Path) -> str:
    """The digest of a store entry's content, as :func:`file_digest` of its files but its manifest."""
    return _digest_files(entry, [p for p in _files(entry) if p.relative_to(entry).parts != (MANIFEST,)])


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

    def verified(self, stage: str, digest: str) -> bool:
        """Whether the stored entry is whole: its content has the digest its manifest records.

        False (with one warning line naming the entry) for an entry whose content differs, whose
        manifest is unreadable or records no digest; False without a word when there is no entry.
        """
        final = self.object_path(stage, digest)
        if not self.has(stage, digest):
            return False
        try:
            recorded = json.loads((final / MANIFEST).read_text()).get("content_digest")
        except (OSError, ValueError, AttributeError):
            recorded = None
        if recorded is not None and recorded == content_digest(final):
            return True
        why = "records no content digest" if recorded is None else "content does not match its recorded digest"
        print(f"warning: stage store entry {final}: {why} (torn or edited); recomputing it", file=sys.stderr)
        self._event("mismatch", stage, digest)
        return False

    def remove_abandoned(self) -> list[Path]:
        """Remove the temporary directories whose filling process is gone (on this host); returns them."""
        removed = []
        for folder in sorted((self.root / "tmp").iterdir()):
            found = owner.folder_owner(folder)
            if found is not None and found.is_gone():
                shutil.rmtree(folder, ignore_errors=True)
                removed.append(folder)
        return removed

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
        with self.lock(f"{stage}-{digest}"):  # held while verifying: no writer replaces the entry meanwhile
            if self.verified(stage, digest):
                self._event("hit", stage, digest)
                return StageOutput(stage, digest, final, computed=False)
            tmp = self.root / "tmp" / f"{stage}-{digest[:16]}-{uuid.uuid4().hex[:8]}"
            tmp.mkdir(parents=True)
            owner.claim(tmp)
            checkpoints = self.checkpoint_dir(stage, digest)
            checkpoints.mkdir(parents=True, exist_ok=True)
            started = time.time()
            try:
                summary = compute(StageWork(out_dir=tmp, checkpoint_dir=checkpoints))
                (tmp / owner.OWNER_FILE).unlink(missing_ok=True)  # the content digest covers only what compute wrote
                manifest = {
                    "stage": stage,
                    "digest": digest,
                    "content_digest": content_digest(tmp),
                    "describe": dict(describe or {}),
                    "summary": dict(summary or {}),
                    "seconds": round(time.time() - started, 3),
                    "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                }
                (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, default=str))
                final.parent.mkdir(parents=True, exist_ok=True)
                if final.exists():  # a torn entry, or a stale partial directory from a foreign writer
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
