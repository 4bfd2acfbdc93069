"""The PVH's fidelity against the body the studio knows: IoU, joints within a voxel, centroid error."""

from __future__ import annotations

import numpy as np
import pytest

from mvvbench.studio.body_truth import points_inside
from mvvbench.studio.raycast import Primitives
from mvvbench.volume.fidelity import body_voxels, frame_fidelity, summarise
from mvvbench.volume.grid import VoxelGrid

GRID = VoxelGrid(np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 2.0]), 0.05)


def capsule(a, b, radius: float) -> Primitives:
    none3, none33 = np.zeros((0, 3)), np.zeros((0, 3, 3))
    return Primitives(np.array([a], float), np.array([b], float), np.array([radius]), np.zeros((1, 3)), none3, none33, none3, none3)


def test_body_voxels_are_the_centres_inside_the_solids() -> None:
    body = capsule([0.0, 0.0, 0.5], [0.0, 0.0, 1.5], 0.1)
    voxels = body_voxels(GRID, lambda p: points_inside(body, p), body.bounding_boxes()[0])
    centres = GRID.voxel_centres(voxels)
    assert np.all(np.hypot(centres[:, 0], centres[:, 1]) <= 0.1 + 1e-6)
    # a capsule of radius r and length L holds pi r^2 L + 4/3 pi r^3 of volume
    expected = (np.pi * 0.1**2 * 1.0 + 4 / 3 * np.pi * 0.1**3) / 0.05**3
    assert voxels.size == pytest.approx(expected, rel=0.15)


def test_a_hull_equal_to_the_body_scores_perfectly_and_a_torso_alone_loses_the_limbs() -> None:
    body = capsule([0.0, 0.0, 0.2], [0.0, 0.0, 1.8], 0.12)
    voxels = body_voxels(GRID, lambda p: points_inside(body, p), body.bounding_boxes()[0])
    joints = np.array([[0.0, 0.0, z] for z in np.linspace(0.2, 1.8, 21)])
    centroid = GRID.voxel_centres(voxels).astype(np.float64).mean(axis=0)
    exact = frame_fidelity(GRID, voxels, voxels, joints, centroid)
    assert exact.iou == 1.0 and exact.joints_within_voxel == 1.0 and exact.centroid_error_m == pytest.approx(0.0, abs=1e-6)
    z = GRID.voxel_centres(voxels)[:, 2]
    torso = voxels[(z > 0.8) & (z < 1.2)]
    partial = frame_fidelity(GRID, torso, voxels, joints, centroid)
    assert partial.iou == pytest.approx(torso.size / voxels.size)
    assert partial.joints_within_voxel < 0.5
    assert summarise([exact.as_array(), partial.as_array()])["iou"] == pytest.approx((1.0 + partial.iou) / 2)


def test_features_of_a_studio_capture_measure_the_hull_against_the_body_and_track_it(tmp_path, monkeypatch) -> None:
    from mlflow import MlflowClient

    from mvvbench.cli import main
    from mvvbench.volume.features import FeatureSet

    monkeypatch.chdir(tmp_path)
    main(["synth", "dataset=rom", "profile=smoke", "output=rom.mcap", "studio.rom.performers=1"])
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    main(["features", "rom.mcap", "output=features", "profile=smoke", "cache_dir=cache", f"tracking_uri={uri}"])
    features = FeatureSet.load(tmp_path / "features")
    per_frame = np.load(next((tmp_path / "cache").rglob("fidelity.npy")))
    assert per_frame.shape == (len(features), 5) and np.all(np.isfinite(per_frame))
    measured = features.meta["fidelity"]
    assert measured["frames"] == len(features) and 0 < measured["iou"] <= 1
    client = MlflowClient(tracking_uri=uri)
    (run,) = client.search_runs([client.get_experiment_by_name("mvvbench-features").experiment_id])
    assert run.info.status == "FINISHED" and run.data.params["capture_digest"] == features.meta["capture_digest"]
    assert run.data.metrics["volume/iou"] == pytest.approx(measured["iou"])
    assert run.data.metrics["volume/joints_within_voxel_pct"] == pytest.approx(measured["joints_within_voxel_pct"])
