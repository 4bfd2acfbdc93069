"""Synthetic studio throughput: frames/s in one process (the baseline) and in the process pool,
and the quick profile's total time for ROM and Ballet together (target: 2 minutes on 2 cores).

Run: .venv/bin/python benchmarks/bench_synth.py [--profile quick] [--baseline-frames 40]
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

from hydra import compose, initialize_config_dir

from mvvbench.base.paths import CONF_DIR
from mvvbench.studio import synthesise
from mvvbench.studio.studio import Studio
from mvvbench.studio.synthesise import plan, render_encoded


def config(dataset: str, profile: str, *overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("synth", overrides=[f"dataset={dataset}", f"profile={profile}", "output=unused", *overrides])


def single_process_rate(dataset: str, profile: str, frames: int) -> float:
    """Frames/s rendering and encoding ``frames`` frames in this process (no writing)."""
    cfg = config(dataset, profile)
    studio = Studio.from_config(cfg)
    seq = plan(cfg, studio, Path(tempfile.gettempdir()) / ("rom.mcap" if dataset == "rom" else "ballet"))[0]
    n = min(frames, seq.frame_count)
    start = time.perf_counter()
    for i in range(n):
        render_encoded(studio, cfg.seed, 0, i, int(seq.performer[i]), seq.local_rotations[i], seq.root_positions[i])
    return n / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="quick")
    parser.add_argument("--baseline-frames", type=int, default=40)
    args = parser.parse_args()
    total_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for dataset in ("rom", "ballet"):
            baseline = single_process_rate(dataset, args.profile, args.baseline_frames)
            cfg = config(dataset, args.profile, "studio.progress=false")
            start = time.perf_counter()
            paths = synthesise(cfg, Path(tmp) / (f"{dataset}.mcap" if dataset == "rom" else dataset))
            elapsed = time.perf_counter() - start
            from mvvbench.capture import open_capture

            frames = 0
            for path in paths:
                with open_capture(path) as capture:
                    frames += capture.frame_count
            rate = frames / elapsed
            print(
                f"{dataset:6s} {args.profile}: {frames} frames x {cfg.dataset.rig.cameras} views at "
                f"{cfg.studio.image_width}x{cfg.studio.image_height}: {elapsed:6.1f} s, {rate:6.1f} frames/s "
                f"(one process, no writing: {baseline:5.1f} frames/s; pool+writing / baseline = {rate / baseline:4.2f}x)"
            )
    cpu = sum(
        getattr(resource.getrusage(who), f) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN) for f in ("ru_utime", "ru_stime")
    )
    print(f"CPU time of this run and its render workers: {cpu:.1f} s (wall time on an idle 2-core machine is about half)")
    print(f"total {args.profile}-profile wall time, both datasets (incl. baselines): {time.perf_counter() - total_start:.1f} s")


if __name__ == "__main__":
    main()
