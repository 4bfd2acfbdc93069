"""What labels a report: the command and commit that made it, the store, the runs' profile, the date."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from urllib.parse import urlsplit, urlunsplit


def redact_uri(uri: str) -> str:
    """The URI without a password in its user part (``http://u:secret@h`` -> ``http://u:***@h``)."""
    parts = urlsplit(uri)
    if parts.password is None:
        return uri
    host = parts.netloc.rsplit("@", 1)[1]
    return urlunsplit(parts._replace(netloc=f"{parts.username}:***@{host}"))


@dataclass(frozen=True)
class ReportLabel:
    """Provenance printed on every table, figure and the index.

    Attributes:
        command: the command line that made the report.
        commit: git commit of the report code (``<sha>[-dirty]`` or ``unknown``).
        tracking_uri: the store read (password redacted).
        profiles: table -> profile of the runs it reports (None: no runs).
        run_commits: table -> sorted distinct ``mvvbench.git_commit`` of its cells.
        run_versions: table -> sorted distinct ``mvvbench.versions`` of its cells (the numerical
            libraries they computed with; ``requirements.lock`` pins them).
        sweeps: table -> sorted names of the sweeps its cells come from.
        date_utc: when the report was made, ISO 8601, seconds.
    """

    command: str
    commit: str
    tracking_uri: str
    profiles: dict[str, str | None]
    run_commits: dict[str, list[str]]
    run_versions: dict[str, list[str]]
    sweeps: dict[str, list[str]]
    date_utc: str

    @staticmethod
    def now() -> str:
        return dt.datetime.now(dt.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")

    def lines(self, table: str | None = None) -> list[str]:
        """Plain-text label lines; with ``table``, only that table's runs."""
        tables = [table] if table else sorted(self.profiles)
        lines = [
            f"Command: {self.command}",
            f"Report commit: {self.commit}",
            f"Tracking URI: {redact_uri(self.tracking_uri)}",
            f"Date (UTC): {self.date_utc}",
        ]
        for name in tables:
            profile = self.profiles.get(name) or "none (no finished runs)"
            commits = ", ".join(self.run_commits.get(name, [])) or "none"
            sweeps = ", ".join(self.sweeps.get(name, [])) or "none"
            lines.append(f"{name}: profile {profile}; runs' commit {commits}; sweeps {sweeps}")
            versions = " | ".join(self.run_versions.get(name, [])) or "not recorded"
            lines.append(f"{name}: runs' libraries {versions}")
        return lines

    def markdown(self, table: str | None = None) -> str:
        """The label as a Markdown block quote, one fact per line."""
        return "\n".join(f"> {line}  " for line in self.lines(table)).rstrip()

    def footer(self) -> str:
        """A one-line label for the foot of a figure."""
        profiles = ", ".join(f"{t} {p}" for t, p in sorted(self.profiles.items()) if p)
        return (
            f"{self.command}  |  commit {self.commit[:12]}  |  {redact_uri(self.tracking_uri)}  |  "
            f"profile {profiles or 'none'}  |  {self.date_utc}"
        )
