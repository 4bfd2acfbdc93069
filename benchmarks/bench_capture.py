"""Capture I/O: write rate, random access through the chunk index against a linear scan, streaming
rate and the digest against hashing the whole file. Ratios are against baselines of the same run.

    .venv/bin/python benchmarks/bench_capture.py [--frames 200] [--cameras 8] [--width 320 --height 240]
"""

from __future__ import annotations

import argparse
import hashlib
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from mvvbench.capture import CaptureMetadata, CaptureWriter, open_capture
from mvvbench.capture.camera import Camera


def _rig(cameras: int, width: int, height: int) -> list[Camera]:
    angles = np.linspace(0, 2 * np.pi, cameras, endpoint=False)
    return [
        Camera.look_at(
            f"cam{i}", np.array([2.5 * np.cos(a), 2.5 * np.sin(a), 1.6]), np.array([0, 0, 1.0]), focal_px=width, width=width, height=height
        )
        for i, a in enumerate(angles)
    ]


def _images(rng: np.random.Generator, cameras: int, width: int, height: int) -> list[np.ndarray]:
    base = np.zeros((height, width, 3), np.uint8)
    base[:] = (190, 90, 30)
    out = []
    for c in range(cameras):
        image = base.copy()
        x, y = rng.integers(0, width // 2), rng.integers(0, height // 2)
        image[y : y + height // 3, x : x + width // 6] = (40 + 20 * c, 120, 200)
        out.append(np.clip(image + rng.normal(0, 3, image.shape), 0, 255).astype(np.uint8))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--cameras", type=int, default=8)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    rig = _rig(args.cameras, args.width, args.height)
    frames = [_images(rng, args.cameras, args.width, args.height) for _ in range(args.frames)]
    meta = CaptureMetadata("bench", "bench", "1", 0, [-2, -2, 0], [2, 2, 2.5], 25.0, args.cameras, "bench")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        start = time.perf_counter()
        with CaptureWriter(path, metadata=meta, cameras=rig) as writer:
            for k, images in enumerate(frames):
                writer.write_frame(k * 40_000_000, images)
        write_s = time.perf_counter() - start
        print(f"capture: {args.frames} frames x {args.cameras} cameras {args.width}x{args.height} JPEG, {path.stat().st_size / 1e6:.1f} MB")
        print(f"write:            {args.frames / write_s:8.1f} frames/s (JPEG encoding included)")

        start = time.perf_counter()
        capture = open_capture(path)
        open_s = time.perf_counter() - start
        picks = rng.integers(0, args.frames, size=20)
        start = time.perf_counter()
        for k in picks:
            capture.encoded_images(int(k))
        indexed_s = (time.perf_counter() - start) / len(picks)

        start = time.perf_counter()
        for k in picks[:5]:
            t = int(capture.timestamps_ns[k])
            with open(path, "rb") as f:
                [m for _, _, m in make_reader(f).iter_messages(log_time_order=False) if m.log_time == t]
        scan_s = (time.perf_counter() - start) / 5
        print(f"open:             {open_s * 1e3:8.2f} ms")
        print(
            f"frame(i) indexed: {indexed_s * 1e3:8.2f} ms   linear-scan baseline {scan_s * 1e3:8.2f} ms   ratio {scan_s / indexed_s:6.1f}x faster"
        )

        start = time.perf_counter()
        count = sum(1 for _ in capture)
        stream_s = time.perf_counter() - start
        start = time.perf_counter()
        decoded = sum(len(frame.images) for frame in open_capture(path))
        decode_s = time.perf_counter() - start
        print(
            f"stream encoded:   {count / stream_s:8.1f} frames/s;  with full JPEG decode {args.frames / decode_s:8.1f} frames/s ({decoded} images)"
        )

        fresh = open_capture(path)
        start = time.perf_counter()
        digest = fresh.digest
        digest_s = time.perf_counter() - start
        fresh.close()
        start = time.perf_counter()
        hashlib.sha256(path.read_bytes()).hexdigest()
        sha_s = time.perf_counter() - start
        print(
            f"digest:           {digest_s * 1e3:8.2f} ms   whole-file sha256 baseline {sha_s * 1e3:8.2f} ms   ratio {sha_s / digest_s:6.1f}x  [{digest[:12]}]"
        )
        capture.close()


if __name__ == "__main__":
    main()
