"""Nearest-neighbour search for the NN and PLE embeddings: brute force (a matrix product, the
default) against kd-trees (scipy's cKDTree, as the paper; scikit-learn's KD tree) at the paper's
descriptor widths, 1K and 4K. Descriptors lie on a low-dimensional pose manifold plus noise, as
CNN1 descriptors of a performer do (tests/support/synthetic.py). Times include building the
index; ratios are against brute force in the same run.

    .venv/bin/python benchmarks/bench_nearest.py [--train 5000] [--queries 1000] [--dims 1024 4096]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from sklearn.neighbors import NearestNeighbors

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))  # the tests' helpers (not in the package)

from support.synthetic import smooth_pose_mapping

from mvvbench.embeddings.nearest import DescriptorIndex


def _timed(search: Callable[[], np.ndarray]) -> tuple[float, np.ndarray]:
    start = time.perf_counter()
    indices = search()
    return time.perf_counter() - start, indices


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=int, default=5000)
    parser.add_argument("--queries", type=int, default=1000)
    parser.add_argument("--dims", type=int, nargs="+", default=[1024, 4096])
    parser.add_argument("--k", type=int, default=5)
    args = parser.parse_args()
    for dims in args.dims:
        train, _ = smooth_pose_mapping(args.train, descriptor_dims=dims, latent_dims=8, seed=0)
        queries, _ = smooth_pose_mapping(args.queries, descriptor_dims=dims, latent_dims=8, seed=1)
        searches = {
            "brute (matrix product)": lambda: DescriptorIndex(train, "brute").query(queries, k=args.k)[1],
            "scipy cKDTree": lambda: DescriptorIndex(train, "kdtree").query(queries, k=args.k)[1],
            "sklearn KDTree": lambda: (
                NearestNeighbors(n_neighbors=args.k, algorithm="kd_tree").fit(train).kneighbors(queries, return_distance=False)
            ),
        }
        results = {name: _timed(search) for name, search in searches.items()}
        base_time, base_indices = results["brute (matrix product)"]
        print(f"{args.train} train x {args.queries} queries, {dims}-D, k={args.k}:")
        for name, (seconds, indices) in results.items():
            agree = float(np.mean(np.sort(indices, axis=1) == np.sort(base_indices, axis=1)))
            print(
                f"  {name:24s} {seconds:8.3f} s   {seconds / base_time:7.1f}x brute's time   "
                f"neighbours equal to brute's: {100 * agree:.1f}%"
            )


if __name__ == "__main__":
    main()
