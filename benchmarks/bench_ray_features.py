"""Feature extraction on 2 Ray workers against one process, in the same run.

Studio: 9 cameras (1280 x 720, f = 700 px) on a 7 m ring around an 8 x 4 x 2 m volume; a capsule
mannequin in 8 poses, cycled, on the screen colour; mattes decoded at 1/2, N = 64 histograms (the
studio of benchmarks/bench_volume.py). ``extract_features`` over the whole capture, from the MCAP
bytes to the written arrays: in this process (``workers=1``), then with ``executor=ray`` and 2
actors on a local 2-CPU cluster started before the clock (its start is printed apart; the actors'
start, the projection map's trip through the object store and the writing are timed). The two
feature sets are checked to be bitwise equal. Target: >= 1.6x.

One process already runs OpenCV's per-view work on every core, while each worker (Ray's, or
the local pool's) keeps OpenCV to one thread, its share of the cores. So the ratio against one
process is what a 2-core machine gains from Ray, and the ratio against one process on one core
(``cv2.setNumThreads(1)``, timed too) is how the workers scale: a cluster's nodes each add a
worker's share.

The machine is shared: each figure is the median of repeats, and the load average is printed
before and after. Run: ``.venv/bin/python benchmarks/bench_ray_features.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))  # the tests' helpers (not in the package)

from config_support import representation
from support.analytic import camera_ring, mannequin, render_silhouette

from mvvbench.base.executors import Executor
from mvvbench.capture import format as fmt
from mvvbench.capture.camera import Camera
from mvvbench.capture.writer import CaptureWriter
from mvvbench.volume.features import ARRAYS, extract_features

VOLUME_MIN, VOLUME_MAX = np.array([-4.0, -2.0, 0.0]), np.array([4.0, 2.0, 2.0])
OVERRIDES = ["histogram.bins=64", "decode.reduction=2"]  # conf/representation/spatial.yaml with these
WORKERS = 2


def studio_image(camera: Camera, solid: object) -> np.ndarray:
    """(H, W, 3) BGR: the mannequin on the screen colour, its silhouette traced at 1/4 and upsampled."""
    K = camera.K.copy()
    K[:2, :2] /= 4
    K[:2, 2] = (K[:2, 2] + 0.5) / 4 - 0.5
    small = Camera(camera.name, K, camera.dist, camera.R, camera.t, camera.width // 4, camera.height // 4)
    mask = render_silhouette(small, solid)
    image = np.where(mask[..., None], np.uint8([60, 110, 190]), np.uint8([200, 75, 20])).astype(np.uint8)
    return cv2.resize(image, (camera.width, camera.height), interpolation=cv2.INTER_LINEAR)


def write_capture(path: Path, frames: int) -> None:
    """``frames`` frames of the mannequin (8 poses, cycled) seen by the 9-camera ring, as MCAP."""
    cameras = camera_ring(9, radius=7.0, target=(0.0, 0.0, 1.0), heights=(1.5, 2.8), focal_px=700.0, width=1280, height=720)
    poses = []
    for p in range(8):
        solid = mannequin((-1.5 + 3.0 * p / 8, 0.4 * np.sin(p), 0.0), heading=0.8 * p)
        poses.append([cv2.imencode(".jpg", studio_image(c, solid), [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes() for c in cameras])
    metadata = fmt.CaptureMetadata(
        dataset="bench",
        generator="bench_ray_features",
        generator_version="1",
        seed=0,
        volume_min=VOLUME_MIN,
        volume_max=VOLUME_MAX,
        frame_rate=25.0,
        camera_count=len(cameras),
        sequence="bench",
    )
    with CaptureWriter(path, metadata=metadata, cameras=cameras) as writer:
        for i in range(frames):
            writer.write_frame(i * 40_000_000, poses[i % 8])


def timed(run, repeats: int) -> tuple[float, Path]:
    """Median seconds of ``run(repeat) -> feature set directory``, and the last directory."""
    seconds = []
    for r in range(repeats):
        start = time.perf_counter()
        stored = run(r)
        seconds.append(time.perf_counter() - start)
    return statistics.median(seconds), stored


def load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames and repeats")
    args = parser.parse_args()
    frames, repeats = (192, 1) if args.quick else (480, 3)
    import ray

    print(f"load average (1/5/15 min) before: {load()} on {os.cpu_count()} cores")
    spatial = representation("spatial", OVERRIDES)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        capture = tmp / "bench.mcap"
        write_capture(capture, frames)
        alone_s, alone = timed(lambda r: extract_features(capture, spatial, cache_dir=tmp / f"one{r}", workers=1, progress=False), repeats)
        opencv_threads = cv2.getNumThreads()
        cv2.setNumThreads(1)
        try:
            one_core_s, _ = timed(
                lambda r: extract_features(capture, spatial, cache_dir=tmp / f"core{r}", workers=1, progress=False), repeats
            )
        finally:
            cv2.setNumThreads(opencv_threads)
        start = time.perf_counter()
        ray.init(address="local", num_cpus=WORKERS, _node_ip_address="127.0.0.1", include_dashboard=False, log_to_driver=False)
        cluster_s = time.perf_counter() - start
        try:
            executor = Executor("ray")
            ray_s, distributed = timed(
                lambda r: extract_features(capture, spatial, cache_dir=tmp / f"ray{r}", workers=WORKERS, executor=executor, progress=False),
                repeats,
            )
        finally:
            ray.shutdown()
        equal = all((alone / f"{n}.npy").read_bytes() == (distributed / f"{n}.npy").read_bytes() for n in (*ARRAYS, "fidelity"))
    print(
        f"extract_features over {frames} frames (9 x 1280x720 JPEG, decode 1/2, N = 64), median of {repeats}: "
        f"one process {alone_s:.1f} s ({frames / alone_s:.0f} frames/s, OpenCV on {opencv_threads} threads); one process on one "
        f"core {one_core_s:.1f} s; {WORKERS} Ray workers {ray_s:.1f} s ({frames / ray_s:.0f} frames/s, actor start and writing "
        f"included; cluster start {cluster_s:.1f} s apart) -> {alone_s / ray_s:.2f}x one process, {one_core_s / ray_s:.2f}x one "
        f"core (target >= 1.6x); feature sets bitwise equal: {equal}"
    )
    print(f"load average (1/5/15 min) after: {load()} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
