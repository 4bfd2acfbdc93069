"""GP regression embedding against scikit-learn's GaussianProcessRegressor on the same data.

Synthetic smooth mapping 64-D descriptors -> 21 joint quaternions (tests/support/synthetic.py),
targets prepared identically (sign-aligned, standardised components; kernel amplitude x RBF +
noise, one kernel for all 84 outputs in both). At 2k pairs: our exact and sparse GP against
scikit-learn's exact GP with its L-BFGS-B capped at ``--sklearn-maxiter`` iterations. At 8k
pairs, fitting scikit-learn's hyperparameters would take far more than a few minutes on a CPU,
so its row conditions on all 8k pairs with the hyperparameters of its 2k fit (time: that fit
plus one factorisation); ours does the same (``hyperparameter_subset``), and our sparse GP
fits its hyperparameters on all 8k. Error = mean joint angle error on held-out pairs, degrees.
Ratios are against scikit-learn in the same run.

    .venv/bin/python benchmarks/bench_gp.py [--sizes 2000 8000] [--test 500] [--exact-at-8k]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Kernel, WhiteKernel

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))  # the tests' helpers (not in the package)

from support.synthetic import smooth_pose_mapping

from mvvbench.embeddings.gp_regression import GaussianProcessEmbedding
from mvvbench.embeddings.preprocessing import PoseStandardiser
from mvvbench.evaluation import joint_angle_error_deg


def _bounded_lbfgs(maxiter: int) -> Callable[..., tuple[np.ndarray, float]]:
    """scikit-learn's optimizer protocol: L-BFGS-B on the negative log marginal likelihood, capped."""

    def optimise(objective: Any, theta: np.ndarray, bounds: np.ndarray) -> tuple[np.ndarray, float]:
        result = scipy.optimize.minimize(objective, theta, method="L-BFGS-B", jac=True, bounds=bounds, options={"maxiter": maxiter})
        return result.x, float(result.fun)

    return optimise


def _sklearn(X: np.ndarray, poses: np.ndarray, queries: np.ndarray, kernel: Kernel, optimizer: Any) -> dict:
    targets = PoseStandardiser()
    Y = targets.fit_transform(poses)
    start = time.perf_counter()
    model = GaussianProcessRegressor(kernel, optimizer=optimizer, n_restarts_optimizer=0).fit(X, Y)
    fitted = time.perf_counter()
    estimate = targets.inverse(model.predict(queries))
    return {"fit": fitted - start, "predict": time.perf_counter() - fitted, "estimate": estimate, "kernel": model.kernel_}


def _ours(X: np.ndarray, poses: np.ndarray, queries: np.ndarray, **options: Any) -> dict:
    start = time.perf_counter()
    model = GaussianProcessEmbedding(pca_dims=None, **options).fit(X, poses)
    fitted = time.perf_counter()
    estimate = model.predict(queries)
    return {"fit": fitted - start, "predict": time.perf_counter() - fitted, "estimate": estimate, "kernel": model.hyperparameters_}


def _label(variant: str, inducing: int | None) -> str:
    return f"ours {variant}" + (f" (M={inducing})" if inducing else "")


def _options(args: argparse.Namespace, variant: str, inducing: int | None) -> dict[str, Any]:
    return {"variant": variant, "iterations": args.iterations, **({"inducing_points": inducing} if inducing else {})}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs=2, default=[2000, 8000], metavar=("SMALL", "LARGE"))
    parser.add_argument("--test", type=int, default=500)
    parser.add_argument("--dims", type=int, default=64)
    parser.add_argument("--iterations", type=int, default=50, help="our L-BFGS iterations")
    parser.add_argument("--inducing", type=int, nargs=2, default=[256, 512], help="inducing points at each size")
    parser.add_argument("--sklearn-maxiter", type=int, default=20)
    parser.add_argument("--exact-at-8k", action="store_true", help="also our exact GP at the large size (GPU)")
    args = parser.parse_args()

    queries, truth = smooth_pose_mapping(args.test, descriptor_dims=args.dims, seed=100)
    queries64 = queries.astype(np.float64)
    small, large = args.sizes
    print(f"GP regression {args.dims}-D descriptors -> 84 quaternion components, {args.test} held-out pairs")
    print(
        f"{'N':>6}  {'model':50s} {'fit s':>8} {'predict s':>9} {'angle err':>9}  {'fit+predict vs sklearn':>22}  error vs sklearn",
        flush=True,
    )
    rows: list[tuple[int, str, dict]] = []

    def report(n: int, name: str, result: dict, base: dict) -> None:
        rows.append((n, name, result))
        error = joint_angle_error_deg(truth, result["estimate"]).mean()
        base_error = joint_angle_error_deg(truth, base["estimate"]).mean()
        speedup = (base["fit"] + base["predict"]) / (result["fit"] + result["predict"])
        print(
            f"{n:6d}  {name:50s} {result['fit']:8.1f} {result['predict']:9.2f} {error:8.3f}d  "
            f"{speedup:20.1f}x faster  {error / base_error:6.3f}x",
            flush=True,
        )

    X, poses = smooth_pose_mapping(small, descriptor_dims=args.dims, seed=0)
    initial = ConstantKernel(1.0) * RBF(1.0) + WhiteKernel(0.01)
    reference = _sklearn(X.astype(np.float64), poses, queries64, initial, _bounded_lbfgs(args.sklearn_maxiter))
    report(small, f"sklearn exact (L-BFGS-B <= {args.sklearn_maxiter} it)", reference, reference)
    for variant, inducing in (("exact", None), ("sparse", args.inducing[0])):
        result = _ours(X, poses, queries, **_options(args, variant, inducing))
        report(small, _label(variant, inducing), result, reference)

    X, poses = smooth_pose_mapping(large, descriptor_dims=args.dims, seed=0)
    large_reference = _sklearn(X.astype(np.float64), poses, queries64, reference["kernel"], None)
    large_reference["fit"] += reference["fit"]  # its hyperparameters cost the 2k fit
    report(large, f"sklearn exact (hyperparameters fit on {small})", large_reference, large_reference)
    subset = _ours(X, poses, queries, **_options(args, "exact", None), hyperparameter_subset=small)
    report(large, f"ours exact (hyperparameters fit on {small})", subset, large_reference)
    for variant, inducing in [("sparse", args.inducing[1])] + ([("exact", None)] if args.exact_at_8k else []):
        result = _ours(X, poses, queries, **_options(args, variant, inducing))
        report(large, _label(variant, inducing), result, large_reference)
    for n, name, result in rows:
        print(f"  {n} {name}: {result['kernel']}")


if __name__ == "__main__":
    main()
