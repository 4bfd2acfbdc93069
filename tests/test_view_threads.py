"""The per-view thread pool: results in input order, any thread count, and it pickles."""

from __future__ import annotations

import pickle

import cv2
import pytest

from mvvbench.volume.view_threads import ViewThreads


@pytest.mark.parametrize("threads", [1, 2, 4])
def test_results_come_back_in_input_order_whatever_the_thread_count(threads: int) -> None:
    before = cv2.getNumThreads()
    cv2.setNumThreads(threads)
    try:
        pool = ViewThreads()
        assert ViewThreads.count(9) == min(threads, 9)
        assert pool.map(lambda i, item: (i, item * 2), list(range(9))) == [(i, 2 * i) for i in range(9)]
    finally:
        cv2.setNumThreads(before)


def test_a_pickled_copy_starts_its_own_pool() -> None:
    pool = ViewThreads()
    pool.map(lambda i, item: item, [1, 2, 3])
    copy = pickle.loads(pickle.dumps(pool))
    assert copy.map(lambda i, item: item + i, [10, 20, 30]) == [10, 21, 32]
