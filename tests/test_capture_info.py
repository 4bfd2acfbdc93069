"""``mvvbench info PATH``: the summary, the validation, and exit code 1 when invalid."""

from __future__ import annotations

import pytest
from capture_support import metadata, rectangle_image, rewrite_capture, ring_cameras, write_small_capture

from mvvbench.capture import CaptureWriter, info


def test_info_prints_summary_and_validation(tmp_path, capsys):
    small = write_small_capture(tmp_path / "small.mcap", frames=3, cameras=2)
    info.main([str(small.path)])
    out = capsys.readouterr().out
    assert "dataset     unit   sequence seq0" in out
    assert "frames      3 at 25 Hz, duration 0.120 s" in out
    assert "cam1   40x30  f=(35.0, 35.0) px" in out and "plumb_bob [0.1, -0.01, 0.001, -0.0005, 0.002]" in out
    assert "/cam0/image" in out and "foxglove.CompressedImage" in out
    assert "performers = p0" in out
    assert "valid (3 frames checked)" in out


def test_info_exits_1_on_an_invalid_capture(tmp_path, capsys):
    small = write_small_capture(tmp_path / "small.mcap", frames=3, cameras=2)
    dropped = small.timestamps_ns[1]
    rewrite_capture(small.path, tmp_path / "bad.mcap", edit=lambda topic, t, data: None if (topic, t) == ("/cam1/image", dropped) else data)
    with pytest.raises(SystemExit) as exit_info:
        info.main([str(tmp_path / "bad.mcap")])
    assert exit_info.value.code == 1
    assert "topic /cam1/image, frame 1: no image from camera cam1" in capsys.readouterr().out


def test_info_exits_1_on_an_unreadable_file_and_recovers_on_request(tmp_path, capsys):
    small = write_small_capture(tmp_path / "small.mcap", frames=3, cameras=2)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(small.path.read_bytes()[:-40])
    with pytest.raises(SystemExit):
        info.main([str(cut)])
    assert "error: " in capsys.readouterr().err
    with pytest.raises(SystemExit):
        info.main([str(cut), "--recover"])
    captured = capsys.readouterr()
    assert "warning: " in captured.err and "[RECOVERED]" in captured.out


def test_duration_is_frames_over_rate_not_the_timestamp_span(tmp_path, capsys):
    rig = ring_cameras(1, width=16, height=12)
    period_ns = round(1e9 / 60)
    with CaptureWriter(tmp_path / "60hz.mcap", metadata=metadata(1, frame_rate=60.0), cameras=rig) as writer:
        for f in range(100):
            writer.write_frame(f * period_ns, [rectangle_image(0, f, 16, 12)])
    info.main([str(tmp_path / "60hz.mcap")])
    assert "frames      100 at 60 Hz, duration 1.667 s" in capsys.readouterr().out
