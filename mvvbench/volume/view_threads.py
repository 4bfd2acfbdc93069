"""A frame's per-view work side by side on OpenCV's threads.

Decoding, keying and quantising one view run on one core each (OpenCV does not split such small
images over its threads), so a frame's views are spread over as many threads as OpenCV may use:
``cv2.getNumThreads()``, the cores, or 1 in a feature-extraction worker, whose parallelism is
over frames. Every piece of work writes only its own part of a shared buffer.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any


class ViewThreads:
    """A thread pool sized by ``cv2.getNumThreads()``, started on first use.

    A copy made by pickling starts its own pool (a pool does not pickle). When OpenCV's thread
    count changes, the next call starts a pool of the new size.
    """

    def __init__(self) -> None:
        self._pool: tuple[int, ThreadPoolExecutor] | None = None

    def __getstate__(self) -> dict:
        return {}

    def __setstate__(self, state: dict) -> None:
        self._pool = None

    @staticmethod
    def count(pieces: int) -> int:
        """How many of ``pieces`` run at once: ``min(cv2.getNumThreads(), pieces)``, at least 1."""
        import cv2

        return max(1, min(cv2.getNumThreads(), pieces))

    def map(self, work: Callable[[int, Any], Any], inputs: Sequence[Any]) -> list[Any]:
        """``[work(i, inputs[i]) for every i]``, side by side; results in input order."""
        threads = self.count(len(inputs))
        if threads <= 1:
            return [work(i, item) for i, item in enumerate(inputs)]
        if self._pool is None or self._pool[0] != threads:
            if self._pool is not None:
                self._pool[1].shutdown(wait=False)
            self._pool = (threads, ThreadPoolExecutor(threads, thread_name_prefix="mvvbench-view"))
        return list(self._pool[1].map(work, range(len(inputs)), inputs))
