"""CNN1/CNN2 training: throughput against a plain PyTorch loop, and fit quality on real features.

``throughput`` (the default): ``fit_cnn1`` (Lightning) against a plain PyTorch loop. Both train
the same network (same initial weights, DA, optimiser) on the same batches from the same loader;
Lightning's run includes what ``fit_cnn1`` really does (per-epoch checkpoints and logging). The
first epoch of each run is a warm-up and is not timed. Runs alternate, and the median over
repeats is reported, so load from other processes hits both sides alike.

    .venv/bin/python benchmarks/bench_training.py [throughput] [--frames 2048] [--epochs 2] [--repeats 5] [--threads 1]  (the quick profile's network)

``fit``: one training as the main job runs it (the profile's composed ``model``/``augment``/
``train`` config plus Hydra overrides, no validation set during training), timed, then the
final network scored without augmentation on its training frames and on the held-out ones:
CNN1 on a ROM feature folder (the profile's ``experiment.rom_test_performers`` last performers
held out; accuracy and MAP), CNN2 on Ballet feature folders, one per sequence (the last
sequence by name held out; MPJPE against the mean training pose's). One JSON line per run.

    .venv/bin/python benchmarks/bench_training.py fit --network cnn1 --features ROM_DIR [--profile quick] [override ...]

Give ``fit`` features of development captures (seed 0, docs/protocol.md), never the reported ones.
    .venv/bin/python benchmarks/bench_training.py fit --network cnn2 --features SEQ_DIR [SEQ_DIR ...] [override ...]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from lightning.pytorch.callbacks import Callback
from omegaconf import OmegaConf

from mvvbench.models.cnn1 import CNN1
from mvvbench.models.data import HistogramSet, make_loader, shell_statistics
from mvvbench.models.train import fit_cnn1, network_kwargs


class EpochClock(Callback):
    """Wall-clock time from each training epoch's start to the next one's (checkpointing included)."""

    def __init__(self) -> None:
        self.starts: list[float] = []

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self.starts.append(time.perf_counter())

    def on_train_end(self, trainer, pl_module) -> None:
        self.starts.append(time.perf_counter())

    def timed_seconds(self) -> float:
        return self.starts[-1] - self.starts[1]  # epoch 0 is the warm-up


def plain_loop_seconds(data: HistogramSet, cfg, seed: int) -> float:
    """Seconds for epochs 1..E of a hand-written loop equivalent to CNN1.training_step."""
    torch.manual_seed(seed)
    sections = {k: OmegaConf.to_container(cfg[k], resolve=True) for k in ("model", "augment", "train")}
    model = CNN1(int(cfg.model.num_classes), descriptor_layer=str(cfg.model.descriptor_layer), **network_kwargs(sections, in_channels=5))
    model.set_input_statistics(*shell_statistics(data))
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    model.to(device).train()
    optimiser = torch.optim.AdamW(model.parameters(), lr=cfg.train.lr, weight_decay=cfg.train.weight_decay)
    loader = make_loader(data, "classification", batch_size=cfg.train.batch_size, shuffle=True)
    # The same deterministic-algorithms setting that fit_cnn1's trainer uses ("warn").
    torch.use_deterministic_algorithms(True, warn_only=True)
    start = 0.0
    for epoch in range(cfg.train.epochs):
        if epoch == 1:
            if device.type == "cuda":
                torch.cuda.synchronize()
            start = time.perf_counter()
        for histograms, classes in loader:
            histograms, classes = histograms.to(device), classes.to(device)
            x, _ = model.augmentation(model.standardise(histograms))
            loss = F.cross_entropy(model.head(model.trunk(x)), classes)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
    if device.type == "cuda":
        torch.cuda.synchronize()
    elapsed = time.perf_counter() - start
    torch.use_deterministic_algorithms(False)
    return elapsed


def lightning_seconds(data: HistogramSet, cfg) -> float:
    clock = EpochClock()
    with tempfile.TemporaryDirectory() as checkpoint_dir:
        fit_cnn1(data, None, cfg, checkpoint_dir=checkpoint_dir, callbacks=[clock])
    return clock.timed_seconds()


def _features(folders: list[str], network: str) -> HistogramSet:
    names = ("histograms", "pose_class", "performer") if network == "cnn1" else ("histograms", "centroids", "joint_positions", "sequence")
    arrays = {n: np.concatenate([np.load(Path(f) / f"{n}.npy", mmap_mode="r") for f in folders]) for n in names}
    return HistogramSet(**arrays, source=",".join(folders))


def fit_main(argv: list[str]) -> None:
    """Time one fit_cnn1 / fit_cnn2 on real features and score it (see the module docstring)."""
    from mvvbench.evaluation.classification import mean_average_precision
    from mvvbench.experiments.main_job import _compose
    from mvvbench.models.data import split_by_performer, split_by_sequence
    from mvvbench.models.inference import predict_class_scores
    from mvvbench.models.train import fit_cnn2, training_summary

    parser = argparse.ArgumentParser(prog="bench_training.py fit", description=fit_main.__doc__)
    parser.add_argument("--network", choices=["cnn1", "cnn2"], default="cnn1")
    parser.add_argument("--features", nargs="+", required=True, help="ROM folder (cnn1) or one folder per Ballet sequence")
    parser.add_argument("--profile", default="quick")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of conf/run.yaml, e.g. train.epochs=30 train.threads=2")
    args = parser.parse_args(argv)
    cfg = _compose("run", [f"profile={args.profile}", *args.overrides])
    model_key = "model" if args.network == "cnn1" else "regression_model"
    sections = {
        name: OmegaConf.to_container(cfg[key], resolve=True)
        for name, key in (("model", model_key), ("augment", "augment"), ("train", "train"))
    }
    fit_cfg = OmegaConf.create({**sections, "train": {**sections["train"], "enable_progress_bar": False}})
    data = _features(args.features, args.network)
    if args.network == "cnn1":
        train, test = split_by_performer(data.labelled(), int(cfg.experiment.rom_test_performers))
        task, fit = "classification", fit_cnn1
    else:
        train, test = split_by_sequence(data, int(cfg.experiment.ballet_test_sequences))
        task, fit = "regression", fit_cnn2
    with tempfile.TemporaryDirectory() as checkpoint_dir:
        wall, cpu = time.perf_counter(), time.process_time()
        model = fit(train, None, fit_cfg, checkpoint_dir=checkpoint_dir)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    summary = training_summary(model, task, train, test, epochs=model.training_summary["epochs"])
    record = {
        "network": args.network,
        "profile": args.profile,
        "overrides": args.overrides,
        "threads": int(fit_cfg["train"]["threads"]),  # the fit computes on train.threads (mvvbench.base.threads)
        "fit_wall_s": round(wall, 1),
        "fit_cpu_s": round(cpu, 1),
        "load_1min": round(os.getloadavg()[0], 1),
        **{k.replace("val_", "test_"): round(v, 4) if isinstance(v, float) else v for k, v in summary.items()},
    }
    if args.network == "cnn1":
        scores = predict_class_scores(model, test.read_histograms(np.arange(len(test))), progress=False)
        record["test_map"] = round(mean_average_precision(test.classes(np.arange(len(test))), scores), 4)
    print(json.dumps(record))


def main() -> None:
    if sys.argv[1:2] == ["fit"]:
        fit_main(sys.argv[2:])
        return
    if sys.argv[1:2] == ["throughput"]:
        sys.argv.pop(1)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2048)
    parser.add_argument("--size", type=int, default=64, help="histogram side N (the small arch's nominal 64)")
    parser.add_argument("--epochs", type=int, default=2, help="epochs per run, the first untimed")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--fc", type=int, default=1024)
    parser.add_argument("--augment", default="da2", choices=["none", "da1", "da2"])
    parser.add_argument("--norm", default="lrn", choices=["lrn", "batch"])
    parser.add_argument("--longitude-padding", default="zeros", choices=["zeros", "circular"])
    parser.add_argument("--threads", type=int, default=1, help="train.threads: torch CPU threads of both loops")
    args = parser.parse_args()
    if args.epochs < 2:
        parser.error("--epochs must be >= 2 (the first is a warm-up)")
    torch.set_num_threads(args.threads)  # the plain loop's; fit_cnn1 fixes its own to train.threads

    rng = np.random.default_rng(0)
    data = HistogramSet(rng.random((args.frames, 5, args.size, args.size), dtype=np.float32), pose_class=rng.integers(0, 20, args.frames))
    from mvvbench.experiments.main_job import _compose

    overrides = [
        "profile=quick",
        f"model.fc={args.fc}",
        f"augment={args.augment}",
        f"train.norm={args.norm}",
        f"train.longitude_padding={args.longitude_padding}",
        f"train.epochs={args.epochs}",
        f"train.batch_size={args.batch_size}",
        f"train.threads={args.threads}",
        "train.scheduler=none",
        "train.enable_progress_bar=false",
    ]
    cfg = OmegaConf.masked_copy(_compose("run", overrides), ["model", "augment", "train"])
    timed_samples = args.frames * (args.epochs - 1)
    plain, lightning = [], []
    for repeat in range(args.repeats):
        plain.append(timed_samples / plain_loop_seconds(data, cfg, seed=repeat))
        lightning.append(timed_samples / lightning_seconds(data, cfg))
        print(f"repeat {repeat}: plain {plain[-1]:8.1f} samples/s   lightning {lightning[-1]:8.1f} samples/s")
    p, lt = statistics.median(plain), statistics.median(lightning)
    device = "cuda" if torch.cuda.is_available() else f"cpu ({torch.get_num_threads()} threads)"
    print(
        f"CNN1-small, {args.size}x{args.size}x5, fc {args.fc}, {args.norm}, {args.longitude_padding} padding, "
        f"batch {args.batch_size}, {args.augment}, {device}"
    )
    print(f"median plain PyTorch loop: {p:.1f} samples/s")
    print(f"median fit_cnn1 (Lightning): {lt:.1f} samples/s")
    print(f"ratio lightning / plain: {lt / p:.3f} ({'within' if lt / p >= 0.9 else 'NOT within'} 10%)")


if __name__ == "__main__":
    main()
