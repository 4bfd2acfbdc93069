"""The capture reads with another MCAP implementation: TypeScript's @mcap/core (and protobufjs,
decoding our own schemas from the descriptors embedded in the file, as Foxglove does)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from capture_support import write_small_capture

from mvvbench.capture import format as fmt
from mvvbench.capture import open_capture

INTEROP = Path(__file__).parent / "interop"


def node_listing(path: Path) -> dict:
    if shutil.which("node") is None or shutil.which("npm") is None:
        if os.environ.get("CI"):
            pytest.fail("node and npm are needed for the interoperability test in CI")
        pytest.skip("node/npm not installed")
    if not (INTEROP / "node_modules").is_dir():
        subprocess.run(["npm", "install", "--no-audit", "--no-fund"], cwd=INTEROP, check=True, capture_output=True, timeout=300)
    result = subprocess.run(["node", str(INTEROP / "list_channels.mjs"), str(path)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_typescript_reader_sees_every_channel_with_its_schema_and_the_same_counts(tmp_path, compression):
    small = write_small_capture(tmp_path / "interop.mcap", frames=4, cameras=2, compression=compression, chunk_size=8192)
    listing = node_listing(small.path)
    with open_capture(small.path) as capture:
        python_counts = {topic: count for topic, (_, count) in capture.topics.items()}
    assert len(listing["channels"]) == len(python_counts) == 2 * 2 + 4
    for channel in listing["channels"]:
        assert channel["schemaName"] == fmt.expected_schema(channel["topic"])
        assert channel["schemaEncoding"] == channel["messageEncoding"] == "protobuf"
        assert channel["schemaBytes"] > 0
    assert listing["counts"] == listing["statisticsCounts"] == python_counts
    assert set(listing["metadata"]) == {fmt.METADATA_RECORD, fmt.SKELETON_RECORD}
    assert listing["attachments"] == [fmt.TIMESTAMPS_ATTACHMENT]


def test_typescript_decodes_our_own_schemas_from_the_embedded_descriptors(tmp_path):
    small = write_small_capture(tmp_path / "decode.mcap", frames=2, cameras=2)
    decoded = node_listing(small.path)["firstDecoded"]
    joints = decoded[fmt.SKELETON_TOPIC]["joints"]
    assert [j["name"] for j in joints][:3] == ["hips", "spine", "chest"]
    head = joints[4]
    np.testing.assert_allclose([head["position"][k] for k in "xyz"], small.poses[0].positions[4])
    w, x, y, z = small.poses[0].local_rotations[4]
    np.testing.assert_allclose([head["local_rotation"][k] for k in "xyzw"], [x, y, z, w])
    assert decoded[fmt.LABELS_TOPIC]["pose_name"] == small.labels[0].pose_name
    transform = decoded[fmt.TF_TOPIC]
    assert (transform["parent_frame_id"], transform["child_frame_id"]) == ("world", "cam0")
    np.testing.assert_allclose([transform["translation"][k] for k in "xyz"], small.cameras[0].centre)
