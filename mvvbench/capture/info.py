"""``mvvbench info PATH``: a capture's summary and its validation; exit code 1 and one line on
stderr when invalid (valid means both a streaming and the indexed reader accept the file)."""

from __future__ import annotations

import argparse
import sys
import warnings

import numpy as np

from mvvbench.capture.errors import CaptureError
from mvvbench.capture.reader import Capture, open_capture
from mvvbench.capture.validation import validate_capture


def duration_s(capture: Capture) -> float:
    """Seconds the capture covers: frames / frame rate (each frame lasts one period, so 100 frames
    at 60 Hz are 1.667 s; the first-to-last timestamp span, ``Capture.duration_s``, is one period less)."""
    rate = capture.metadata.frame_rate
    return capture.frame_count / rate if rate > 0 else 0.0


def describe(capture: Capture) -> str:
    """A human-readable summary: dataset, frames, duration, cameras, topics, metadata."""
    meta = capture.metadata
    lines = [
        f"file        {capture.path} ({capture.size / 1e6:.1f} MB){'  [RECOVERED]' if capture.recovered else ''}",
        f"dataset     {meta.dataset}   sequence {meta.sequence}",
        f"generator   {meta.generator} {meta.generator_version}   seed {'none' if meta.seed is None else meta.seed}",
        f"frames      {capture.frame_count} at {meta.frame_rate:g} Hz, duration {duration_s(capture):.3f} s",
        f"volume      {np.round(meta.volume_min, 3).tolist()} .. {np.round(meta.volume_max, 3).tolist()} m",
        f"skeleton    {'stored (' + str(len(capture.skeleton.names)) + ' joints)' if capture.skeleton else 'none'}",
        f"digest      {capture.digest}",
        f"cameras     {len(capture.cameras)}",
    ]
    for camera in capture.cameras:
        fx, fy, cx, cy = camera.K[0, 0], camera.K[1, 1], camera.K[0, 2], camera.K[1, 2]
        model = "plumb_bob" if camera.dist.size <= 5 else "rational_polynomial"
        coefficients = ", ".join(f"{d:.4g}" for d in camera.dist)
        centre = ", ".join(f"{x:.3f}" for x in camera.centre)
        lines.append(
            f"  {camera.name:<6} {camera.width}x{camera.height}  f=({fx:.1f}, {fy:.1f}) px  c=({cx:.1f}, {cy:.1f})"
            f"  {model} [{coefficients}]  centre ({centre}) m"
        )
    lines.append(f"topics      {len(capture.topics)}")
    width = max(map(len, capture.topics), default=0)
    for topic, (schema, count) in sorted(capture.topics.items()):
        lines.append(f"  {topic:<{width}}  {schema:<28} {count:>7} messages")
    lines.append("metadata")
    for key, value in meta.to_record().items():
        lines.append(f"  {key} = {value}")
    return "\n".join(lines)


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="mvvbench info", description=__doc__)
    parser.add_argument("path", help="a capture .mcap file")
    parser.add_argument("--recover", action="store_true", help="read what survives of a damaged file")
    parser.add_argument("--decode-images", action="store_true", help="also decode every image while validating")
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            capture = open_capture(args.path, recover=args.recover)
        for warning in caught:
            print(f"warning: {warning.message}", file=sys.stderr)
        with capture:
            print(describe(capture))
            report = validate_capture(capture, decode_images=args.decode_images)
    except CaptureError as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(1) from None
    print(f"validation  {report}")
    if not report.ok:
        more = f" (and {len(report.problems) - 1} more problems, listed above)" if len(report.problems) > 1 else ""
        print(f"error: invalid capture: {report.problems[0]}{more}", file=sys.stderr)
        raise SystemExit(1)
