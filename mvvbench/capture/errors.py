"""The one exception type for bad capture input."""

from __future__ import annotations

from pathlib import Path


class CaptureError(Exception):
    """A capture file (or an import source) is malformed.

    The message always names the file and, where known, the MCAP topic, the frame index and
    the byte offset in the file, e.g. ``rom.mcap: topic /cam2/image, frame 17: no image``.

    Attributes:
        message: what is wrong, without the location.
        path: the offending file.
        topic, frame, offset: where in the file, or None where unknown.
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | Path,
        topic: str | None = None,
        frame: int | None = None,
        offset: int | None = None,
    ) -> None:
        self.message = message
        self.path = Path(path)
        self.topic = topic
        self.frame = frame
        self.offset = offset
        super().__init__(str(self))

    @property
    def location(self) -> str:
        """``topic ..., frame ..., byte offset ...`` (the parts that are known)."""
        parts = []
        if self.topic is not None:
            parts.append(f"topic {self.topic}")
        if self.frame is not None:
            parts.append(f"frame {self.frame}")
        if self.offset is not None:
            parts.append(f"byte offset {self.offset}")
        return ", ".join(parts)

    def __str__(self) -> str:
        where = self.location
        return f"{self.path}: {where}: {self.message}" if where else f"{self.path}: {self.message}"

    def __reduce__(self):
        return (_rebuild, (self.message, str(self.path), self.topic, self.frame, self.offset))


def _rebuild(message: str, path: str, topic: str | None, frame: int | None, offset: int | None) -> CaptureError:
    return CaptureError(message, path=path, topic=topic, frame=frame, offset=offset)
