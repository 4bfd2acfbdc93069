"""A fixed number of compute threads for a cell's numerical work.

CPU kernels split their sums by thread (torch's convolutions and reductions, BLAS products), so
the same cell trained on 1 or 2 threads gives different figures: 3.3 MAP points on one CNN1 cell
at 389a5b5, as large as the effects the findings decide. A cell therefore computes with
``train.threads`` threads whatever the machine or the number of cells beside it, and that count
is part of every training stage's key (``conf/train/default.yaml``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def fixed_threads(threads: int) -> Iterator[None]:
    """Run the block with ``threads`` torch intra-op threads and BLAS/OpenMP threads; restore them after."""
    if not isinstance(threads, int) or isinstance(threads, bool) or threads < 1:
        raise ValueError(f"train.threads must be a count >= 1, got {threads!r}")
    import torch
    from threadpoolctl import threadpool_limits

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with threadpool_limits(limits=threads):
            yield
    finally:
        torch.set_num_threads(before)
