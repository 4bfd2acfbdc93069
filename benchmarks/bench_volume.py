"""Volume stage speed: PVH + spherical histogram against a dense NumPy baseline, in one run.

Studio: 9 cameras (1280 x 720, f = 700 px) on a 7 m ring around an 8 x 4 x 2 m volume of 5 cm
voxels (512,000 voxels); a capsule mannequin in 8 poses, cycled, on the screen colour of
conf/synth.yaml (BGR 200, 75, 20), keyed with the default ``matte.key``. Mattes are decoded at 1/2
(640 x 360): a far voxel is then about two pixels wide, the resolution at which the quick
profile's PVH meets the fidelity target (IoU >= 0.6 with the body, >= 95% of the joints within a
voxel; Ballet at 640 x 480). At 1/4 (320 x 180, about a pixel per far voxel) it does not.

1. PVH + histogram from decoded mattes: the dense baseline (every voxel projected into every
   camera per frame with NumPy, every voxel fused, eq. 7 over every voxel within R_max) versus
   ``FrontEnd.process_mattes`` (static projection, coarse-to-fine carving). Target >= 20x and
   >= 250 frames/s in one process.
2. The whole front end from MCAP bytes (read, JPEG decode at 1/2, matte, PVH, histogram) in one
   process (target >= 50 frames/s), and ``extract_features`` with 2 workers, whose figure also
   pays for the projection map, the workers' start and writing the arrays on a short capture.
3. Memory: tracemalloc peak of the per-frame loop over 200 vs 2000 frames, and the process RSS.

The machine is shared, so every figure is the median of repeats and the baseline runs in the
same process. Run: ``.venv/bin/python benchmarks/bench_volume.py [--quick]``.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
import tracemalloc
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))  # the tests' helpers (not in the package)

from config_support import representation, representation_config  # noqa: E402
from support.analytic import camera_ring, mannequin, render_silhouette  # noqa: E402

from mvvbench.capture import format as fmt  # noqa: E402
from mvvbench.capture.camera import Camera  # noqa: E402
from mvvbench.capture.reader import open_capture  # noqa: E402
from mvvbench.capture.writer import CaptureWriter  # noqa: E402
from mvvbench.volume import FrontEnd, dynamic_threshold  # noqa: E402
from mvvbench.volume.features import extract_features  # noqa: E402

VOLUME_MIN, VOLUME_MAX = np.array([-4.0, -2.0, 0.0]), np.array([4.0, 2.0, 2.0])
REDUCTION = 2
OVERRIDES = ["histogram.bins=64", f"decode.reduction={REDUCTION}"]  # conf/representation/spatial.yaml with these
CONFIG = representation_config("spatial", OVERRIDES)


def reduced_camera(camera: Camera, reduction: int) -> Camera:
    """The camera of the 1/reduction image (pixel centres at integers, as the decode gives them)."""
    K = camera.K.copy()
    K[:2, :2] /= reduction
    K[:2, 2] = (K[:2, 2] + 0.5) / reduction - 0.5
    return Camera(camera.name, K, camera.dist, camera.R, camera.t, -(-camera.width // reduction), -(-camera.height // reduction))


def studio_images(cameras: list[Camera], poses: int) -> list[list[np.ndarray]]:
    """Per pose, per camera a full-size BGR image: mannequin on a blue screen (rendered at 1/4, upsampled)."""
    frames = []
    for p in range(poses):
        solid = mannequin((-1.5 + 3.0 * p / poses, 0.4 * np.sin(p), 0.0), heading=0.8 * p)
        images = []
        for camera in cameras:
            mask = render_silhouette(reduced_camera(camera, REDUCTION), solid)
            small = np.where(mask[..., None], np.uint8([60, 110, 190]), np.uint8([200, 75, 20])).astype(np.uint8)
            images.append(cv2.resize(small, (camera.width, camera.height), interpolation=cv2.INTER_LINEAR))
        frames.append(images)
    return frames


class DenseBaseline:
    """The straightforward PVH: project all voxels into all cameras on every frame (NumPy)."""

    def __init__(self, front: FrontEnd) -> None:
        self.front = front
        self.centres = front.grid.voxel_centres().astype(np.float64)

    def project(self, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
        cam = self.centres @ camera.R.T + camera.t
        z = cam[:, 2]
        x, y = cam[:, 0] / z, cam[:, 1] / z
        k1, k2, p1, p2, k3 = (list(camera.dist) + [0.0] * 5)[:5]
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        u = camera.K[0, 0] * xd + camera.K[0, 2]
        v = camera.K[1, 1] * yd + camera.K[1, 2]
        inside = (z > 0) & (u >= -0.5) & (u < camera.width - 0.5) & (v >= -0.5) & (v < camera.height - 0.5)
        return np.floor((u + 0.5) / REDUCTION).astype(np.int64), np.floor((v + 0.5) / REDUCTION).astype(np.int64), inside

    def process(self, mattes: list[np.ndarray]) -> np.ndarray:
        occupancy = np.ones(len(self.centres))
        for camera, matte in zip(self.front.cameras, mattes):
            col, row, inside = self.project(camera)
            h, w = matte.shape
            sample = np.zeros(len(self.centres))
            sample[inside] = matte[np.clip(row[inside], 0, h - 1), np.clip(col[inside], 0, w - 1)]
            occupancy *= sample
        occupancy[occupancy < self.front.config.min_occupancy] = 0.0  # below the carving bound: empty
        mu = occupancy @ self.centres / occupancy.sum()
        cfg, n = self.front.config, self.front.config.bins
        threshold = dynamic_threshold(
            occupancy,
            levels=cfg.threshold_levels,
            grid=cfg.threshold_grid,
            log_min=cfg.threshold_log_min,
            smooth_bins=cfg.threshold_smooth_bins,
            min_prominence=cfg.threshold_min_prominence,
        ).value
        d = self.centres - mu
        r = np.linalg.norm(d, axis=1)
        near = r < cfg.r_max_m
        d, r, p = d[near], r[near], occupancy[near]
        shell = np.searchsorted(self.front.edges[1:-1], r, side="right")
        row = np.minimum(((np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])) + np.pi / 2) * n / np.pi).astype(int), n - 1)
        col = np.floor(np.arctan2(d[:, 1], d[:, 0]) * n / (2 * np.pi)).astype(int) % n
        weight = 1 / (1 + np.exp(-cfg.steepness * (p - threshold))) - 1 / (1 + np.exp(cfg.steepness * threshold))
        return np.bincount((shell * n + row) * n + col, weights=weight, minlength=5 * n * n).reshape(5, n, n)


def median_rate(run, frames: int, repeats: int) -> float:
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        rates.append(frames / (time.perf_counter() - start))
    return statistics.median(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames and repeats")
    args = parser.parse_args()
    repeats = 3 if args.quick else 5
    cameras = camera_ring(9, radius=7.0, target=(0.0, 0.0, 1.0), heights=(1.5, 2.8), focal_px=700.0, width=1280, height=720)
    t0 = time.perf_counter()
    front = FrontEnd(cameras, VOLUME_MIN, VOLUME_MAX, CONFIG)
    print(
        f"projection map: {front.grid.voxel_count} voxels x {len(cameras)} cameras in {time.perf_counter() - t0:.1f} s "
        f"(once per capture); mattes {front.projection.image_sizes[0]} (1/{front.reduction})"
    )
    frames = studio_images(cameras, 8)
    decoded = [
        [cv2.resize(image, front.projection.image_sizes[c], interpolation=cv2.INTER_AREA) for c, image in enumerate(f)] for f in frames
    ]
    stacks = []
    for images in decoded:
        stack = front.projection.new_matte_stack()
        front.projection.pack([m.copy() for m in front.mattes_from_images(images).views], stack)
        stacks.append(stack)

    # 1. PVH + histogram from decoded mattes.
    baseline = DenseBaseline(front)
    dense_frames = 2 if args.quick else 4
    dense_rate = median_rate(lambda: [baseline.process(s.views) for s in stacks[:dense_frames]], dense_frames, 3)
    fast_frames = 200 if args.quick else 400
    fast_rate = median_rate(lambda: [front.process_mattes(stacks[i % 8]) for i in range(fast_frames)], fast_frames, repeats)
    resampled = front.config
    front.config = replace(resampled, histogram_sampling="scatter")  # the baseline's histogram
    scatter_rate = median_rate(lambda: [front.process_mattes(stacks[i % 8]) for i in range(fast_frames)], fast_frames, repeats)
    reference, ours = baseline.process(stacks[3].views), front.process_mattes(stacks[3]).histogram
    front.config = resampled
    agreement = np.abs(reference - ours).sum() / reference.sum()
    print(
        f"[1] PVH + histogram from mattes: dense NumPy baseline {dense_rate:.2f} frames/s; ours {fast_rate:.0f} frames/s "
        f"(histogram sampling: {resampled.histogram_sampling}) -> {fast_rate / dense_rate:.0f}x, {scatter_rate:.0f} frames/s "
        f"(scatter, the baseline's histogram) -> {scatter_rate / dense_rate:.0f}x; targets >= 20x and >= 250 frames/s. "
        f"Scatter histograms agree with the baseline to {agreement:.1e} relative L1"
    )

    # 2. The whole front end from MCAP bytes.
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        count = 96 if args.quick else 384
        metadata = fmt.CaptureMetadata(
            dataset="bench",
            generator="bench_volume",
            generator_version="1",
            seed=0,
            volume_min=VOLUME_MIN,
            volume_max=VOLUME_MAX,
            frame_rate=25.0,
            camera_count=len(cameras),
            sequence="bench",
        )
        encoded = [[cv2.imencode(".jpg", im, [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes() for im in f] for f in frames]
        with CaptureWriter(path, metadata=metadata, cameras=cameras) as writer:
            for i in range(count):
                writer.write_frame(i * 40_000_000, encoded[i % 8])
        with open_capture(path) as capture:

            def stream() -> None:
                for i in range(count):
                    front.process_encoded(capture.encoded_images(i))

            stream_rate = median_rate(stream, count, repeats)
        rates = []
        for r in range(3):
            start = time.perf_counter()
            extract_features(
                path,
                representation("spatial", OVERRIDES),
                cache_dir=Path(tmp) / f"c{r}",
                workers=2,
                progress=False,
            )
            rates.append(count / (time.perf_counter() - start))
        print(
            f"[2] front end from MCAP bytes (read, decode 1/{REDUCTION}, matte, PVH, histogram): one process {stream_rate:.0f} frames/s "
            f"(target >= 50 frames/s); "
            f"extract_features over {count} frames, 2 workers, incl. the projection map, "
            f"worker start and writing: {statistics.median(rates):.0f} frames/s "
            f"({len(encoded[0][0]) // 1024} KiB per 1280x720 JPEG)"
        )

    # 3. Memory does not grow with sequence length.
    peaks = {}
    for length in (200, 2000):
        tracemalloc.start()
        for i in range(length):
            front.process_mattes(stacks[i % 8])
        peaks[length] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    for i in range(3000):
        front.process_mattes(stacks[i % 8])
    rss_after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"[3] memory: tracemalloc peak {peaks[200]:.1f} MiB over 200 frames, {peaks[2000]:.1f} MiB over 2000 "
        f"(ratio {peaks[2000] / peaks[200]:.2f}); max RSS {rss_before:.0f} MiB -> {rss_after:.0f} MiB after 3000 more frames"
    )


if __name__ == "__main__":
    main()
