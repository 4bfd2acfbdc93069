"""Which process owns a run or a temporary folder, and whether that process is gone.

An owner is ``(host, pid, start)``: ``start`` is the process's start time in clock ticks since
boot (``/proc/<pid>/stat``, field 22), so a pid the kernel has since given to another process
does not pass for the owner. Only an owner on this host can be proven gone; one elsewhere is
presumed alive (its host may share the store or the file system).
"""

from __future__ import annotations

import json
import os
import socket
from dataclasses import asdict, dataclass
from pathlib import Path


def _start_ticks(pid: int) -> str:
    """The start time of process ``pid`` (``/proc``), ``""`` where ``/proc`` does not tell."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    # The command name (field 2) is in parentheses and may hold spaces: count from its end.
    return stat[stat.rindex(")") + 2 :].split()[19]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: it exists
        return True
    return True


@dataclass(frozen=True)
class Owner:
    """A process: its ``host`` name, ``pid`` and ``start`` time (see the module docstring)."""

    host: str
    pid: int
    start: str

    @classmethod
    def current(cls) -> Owner:
        return cls(socket.gethostname(), os.getpid(), _start_ticks(os.getpid()))

    @classmethod
    def parse(cls, text: str) -> Owner | None:
        """The owner :meth:`__str__` wrote (``host:pid:start``), or None for other text."""
        host, _, rest = text.rpartition(":")
        host, _, pid = host.rpartition(":")
        if not host or not pid.isdigit():
            return None
        return cls(host, int(pid), rest)

    def __str__(self) -> str:
        return f"{self.host}:{self.pid}:{self.start}"

    def is_gone(self) -> bool:
        """True when this host can prove the process has ended (or its pid now names another)."""
        if self.host != socket.gethostname():
            return False
        if not _alive(self.pid):
            return True
        return bool(self.start) and _start_ticks(self.pid) not in ("", self.start)


OWNER_FILE = ".owner.json"


def claim(folder: Path) -> None:
    """Record the current process as the owner of ``folder`` (a file inside it)."""
    (folder / OWNER_FILE).write_text(json.dumps(asdict(Owner.current())))


def folder_owner(folder: Path) -> Owner | None:
    """The owner :func:`claim` recorded in ``folder``, or None."""
    try:
        fields = json.loads((folder / OWNER_FILE).read_text())
        return Owner(str(fields["host"]), int(fields["pid"]), str(fields["start"]))
    except (OSError, ValueError, KeyError, TypeError):
        return None
