"""VOX: soft-argmax, the yaw augmentation of volume and targets, the network, its training, and rotations from positions."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from mvvbench.evaluation import joint_angle_error_deg
from mvvbench.models.vox import (
    VoxNet,
    heatmap_loss,
    position_loss,
    positions_to_rotations,
    rotate_about_vertical,
    soft_argmax_3d,
)
from mvvbench.models.vox_training import VoxModel, fit_vox, load_vox, predict_vox, save_vox
from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.joints import NUM_JOINTS, Skeleton
from mvvbench.skeleton.kinematics import forward_kinematics

R = 1.2  # half-side, metres
S = 16


@pytest.fixture(autouse=True)
def one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def gaussian_volumes(voxels: torch.Tensor, side: int, sigma: float) -> torch.Tensor:
    """(B, J, side, side, side) Gaussians of ``sigma`` cells centred on (B, J, 3) voxel coordinates (x, y, z)."""
    centres = torch.arange(side, dtype=torch.float64) + 0.5
    axes = torch.exp(-((centres - voxels[..., None].double()) ** 2) / (2 * sigma**2))  # (B, J, 3, side)
    return torch.einsum("bjx,bjy,bjz->bjxyz", axes[:, :, 0], axes[:, :, 1], axes[:, :, 2]).float()


def metres_to_voxels(positions: torch.Tensor, side: int) -> torch.Tensor:
    return (positions + R) * side / (2 * R)


def test_soft_argmax_recovers_a_peak_at_a_sub_voxel_position_to_a_tenth_of_a_voxel() -> None:
    generator = torch.Generator().manual_seed(0)
    peaks = 3.0 + torch.rand(4, NUM_JOINTS, 3, generator=generator) * (S - 6.0)  # voxel coordinates, off the grid's centres
    logits = torch.log(gaussian_volumes(peaks, S, sigma=1.0) + 1e-12)  # a Gaussian bump's softmax is the bump
    voxels, metres = soft_argmax_3d(logits, half_side_m=R)
    assert voxels.shape == metres.shape == (4, NUM_JOINTS, 3)
    assert (voxels - peaks).abs().max() < 0.1
    torch.testing.assert_close(metres, voxels * (2 * R / S) - R)
    # A peak on cell (i, j, k)'s centre is at voxel coordinate index + 0.5, x first.
    one_hot = torch.full((1, 1, S, S, S), -30.0)
    one_hot[0, 0, 3, 7, 12] = 30.0
    torch.testing.assert_close(soft_argmax_3d(one_hot, half_side_m=R)[0], torch.tensor([[[3.5, 7.5, 12.5]]]))


def oracle_positions(volumes: torch.Tensor) -> torch.Tensor:
    """(B, J, 3) metres: what a network reads off a volume whose channel j is joint j's blob (logits log v:
    the softmax is the blob itself, and the soft-argmax its centre of mass)."""
    return soft_argmax_3d(torch.log(volumes + 1e-12), half_side_m=R)[1]


def oracle_loss(volumes: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """The position loss of that network."""
    return position_loss(oracle_positions(volumes), targets)


def joint_volumes_and_targets(seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-joint blobs at random points and targets 5-15 cm away from them, so the loss is not ~0."""
    generator = torch.Generator().manual_seed(seed)
    points = (torch.rand(2, NUM_JOINTS, 3, generator=generator) - 0.5) * 1.2  # metres from mu, inside the inscribed sphere
    volumes = gaussian_volumes(metres_to_voxels(points, S), S, sigma=0.8)
    targets = points + (torch.rand(2, NUM_JOINTS, 3, generator=generator) - 0.5) * 0.2
    return volumes, targets


def test_a_quarter_turn_permutes_the_cells_turns_the_targets_and_leaves_the_loss_unchanged() -> None:
    volumes, targets = joint_volumes_and_targets(1)
    turned, turned_targets = rotate_about_vertical(volumes, targets, math.pi / 2)
    # +90 degrees about +Z takes +X to +Y: cell (i, j, k) goes to (S - 1 - j, i, k), torch.rot90 from axis x towards y.
    torch.testing.assert_close(turned, torch.rot90(volumes, 1, dims=(2, 3)), atol=1e-6, rtol=0)
    torch.testing.assert_close(turned_targets, torch.stack([-targets[..., 1], targets[..., 0], targets[..., 2]], dim=-1))
    before, after = oracle_loss(volumes, targets), oracle_loss(turned, turned_targets)
    assert before > 0.03
    assert abs(after - before) < 1e-6


@pytest.mark.parametrize("angle", [0.3, 1.0, math.pi / 4, 2.5, -2.0])
def test_turning_the_volume_and_the_targets_by_any_yaw_leaves_the_loss_unchanged_up_to_interpolation(angle) -> None:
    """Tolerances, from the trilinear resampling of blobs 0.8 cells wide (measured: joints move by at
    most 5 mm, the loss of ~10 cm by at most 0.4 mm): each joint read off the turned volume lies
    within 5% of a 15 cm cell (7.5 mm) of the turned reading, and the loss changes by less than 1% of
    a cell (1.5 mm). Turning one the wrong way, or about another axis, moves joints by decimetres."""
    volumes, targets = joint_volumes_and_targets(2)
    turned, turned_targets = rotate_about_vertical(volumes, targets, angle)
    _, expected = rotate_about_vertical(volumes, oracle_positions(volumes), angle)
    assert torch.linalg.vector_norm(oracle_positions(turned) - expected, dim=-1).max() < 0.05 * 2 * R / S
    assert abs(oracle_loss(turned, turned_targets) - oracle_loss(volumes, targets)) < 0.01 * 2 * R / S
    torch.testing.assert_close(torch.linalg.vector_norm(turned_targets, dim=-1), torch.linalg.vector_norm(targets, dim=-1))


def test_voxnet_gives_one_heatmap_per_joint_at_its_stride_and_names_a_bad_cube() -> None:
    cubes = torch.rand(2, 1, S, S, S)
    assert VoxNet(channels=[4, 8, 8])(cubes).shape == (2, NUM_JOINTS, S, S, S)
    heatmaps, rotations = VoxNet(channels=[4, 8, 8], heatmap_stride=2, rotation_head=True)(cubes)
    assert heatmaps.shape == (2, NUM_JOINTS, S // 2, S // 2, S // 2) and rotations.shape == (2, NUM_JOINTS, 6)
    with pytest.raises(ValueError, match="multiple of 4"):
        VoxNet(channels=[4, 8, 8])(torch.rand(2, 1, 18, 18, 18))
    with pytest.raises(ValueError, match="heatmap_stride must be a power of two"):
        VoxNet(channels=[4, 8], heatmap_stride=4)


def synthetic_frames(count: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubes of a standard body's joints as blobs, in random poses: (cubes, positions relative to mu, rotations)."""
    rng = np.random.default_rng(seed)
    rotations = quat.from_axis_angle(rng.normal(0.0, 0.4, (count, NUM_JOINTS, 3)))
    positions, _ = forward_kinematics(Skeleton.standard(1.7), rotations, np.zeros((count, 3)))
    relative = positions - positions.mean(axis=1, keepdims=True)
    cubes = gaussian_volumes(metres_to_voxels(torch.from_numpy(relative), S), S, sigma=0.7).amax(dim=1, keepdim=True)
    return cubes.numpy(), relative.astype(np.float32), rotations


# A tiny cube network's trunk and recipe (VOX's and VOX3D's tests share them).
TINY_CUBE_NETWORK = {
    "channels": [4, 8, 16],
    "epochs": 2,
    "batch_size": 4,
    "optimizer": "adamw",
    "lr": 3e-3,
    "momentum": 0.9,
    "weight_decay": 0.0,
    "scheduler": "none",
    "warmup_epochs": 0,
    "yaw_deg": 180.0,
}


def tiny_config(**vox) -> dict:
    return {
        "vox": {
            **TINY_CUBE_NETWORK,
            "heatmap_stride": 1,
            "rotation_head": False,
            "rotation_weight": 1.0,
            "heatmap_weight": 0.1,
            "heatmap_sigma": 1.0,
            **vox,
        },
        "train": {
            "seed": 0,
            "threads": 1,
            "accelerator": "cpu",
            "devices": 1,
            "strategy": "auto",
            "precision": "32-true",
            "deterministic": "warn",
            "num_workers": 0,
            "enable_progress_bar": False,
            "checkpoint_every_epochs": 1,
        },
    }


def test_a_tiny_voxnet_overfits_a_handful_of_frames() -> None:
    cubes, targets, _ = synthetic_frames(6, seed=3)
    torch.manual_seed(0)
    vox = tiny_config()["vox"]
    model = VoxModel(
        channels=[4, 8, 16],
        heatmap_stride=1,
        rotation_head=False,
        half_side_m=R,
        yaw_deg=0.0,
        rotation_weight=0.0,
        heatmap_weight=0.1,
        heatmap_sigma=1.0,
        **{key: vox[key] for key in ("optimizer", "lr", "momentum", "weight_decay", "scheduler", "warmup_epochs")},
    )
    optimiser = torch.optim.AdamW(model.parameters(), lr=1e-2)
    batch = (torch.from_numpy(cubes), torch.from_numpy(targets))
    model.log = lambda *args, **kwargs: None  # no trainer attached

    def error() -> float:
        with torch.inference_mode():
            return float(position_loss(model.eval()(batch[0])[0], batch[1]))

    before = error()
    model.train()
    for _ in range(300):
        loss = model.training_step(batch, 0)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    after = error()  # measured: 462 mm -> 16 mm
    assert after < before / 10
    assert after < 0.05  # metres: a third of a 15 cm cell


def test_fit_vox_records_its_config_resumes_and_predicts_world_positions(tmp_path) -> None:
    cubes, targets, rotations = synthetic_frames(8, seed=4)
    cfg = tiny_config(rotation_head=True)
    model = fit_vox(cubes, targets, cfg, half_side_m=R, checkpoint_dir=tmp_path / "ckpt", train_rotations=rotations)
    summary = json.loads((tmp_path / "ckpt" / "training_summary.json").read_text())
    assert summary == model.training_summary and summary["epochs"] == 2 and summary["train_frames"] == 8
    assert {"train_mpjpe_mm", "train_mean_pose_mpjpe_mm", "train_angle_error_deg"} <= set(summary)
    centroids = np.random.default_rng(0).normal(size=(8, 3))
    positions, estimated = predict_vox(model, cubes, centroids=centroids, progress=False)
    relative, _ = predict_vox(model, cubes, progress=False)
    np.testing.assert_allclose(positions, relative + centroids[:, None, :], atol=1e-12)
    assert estimated.shape == (8, NUM_JOINTS, 4)
    np.testing.assert_allclose(np.linalg.norm(estimated, axis=-1), 1.0)
    loaded = load_vox(save_vox(model, tmp_path / "model.ckpt"))
    np.testing.assert_allclose(predict_vox(loaded, cubes, progress=False)[0], relative, atol=1e-6)
    again = fit_vox(cubes, targets, cfg, half_side_m=R, checkpoint_dir=tmp_path / "ckpt", train_rotations=rotations)
    np.testing.assert_allclose(predict_vox(again, cubes, progress=False)[0], relative, atol=1e-6)  # resumed at its end
    with pytest.raises(ValueError, match="different config"):
        fit_vox(cubes, targets, tiny_config(lr=1e-3), half_side_m=R, checkpoint_dir=tmp_path / "ckpt")
    with pytest.raises(ValueError, match="needs train_rotations"):
        fit_vox(cubes, targets, cfg, half_side_m=R, checkpoint_dir=tmp_path / "other")


def test_the_heatmap_loss_is_smallest_for_heatmaps_peaked_at_the_targets() -> None:
    _, targets = joint_volumes_and_targets(5)
    peaked = torch.log(gaussian_volumes(metres_to_voxels(targets, S), S, sigma=1.0) + 1e-9)
    elsewhere = torch.log(gaussian_volumes(metres_to_voxels(-targets, S), S, sigma=1.0) + 1e-9)
    assert heatmap_loss(peaked, targets, half_side_m=R, sigma_voxels=1.0) < heatmap_loss(
        elsewhere, targets, half_side_m=R, sigma_voxels=1.0
    )
    assert heatmap_loss(peaked, targets, half_side_m=R, sigma_voxels=1.0) < heatmap_loss(
        torch.zeros_like(peaked), targets, half_side_m=R, sigma_voxels=1.0
    )


def test_rotations_from_positions_reproduce_the_positions_and_take_the_twist_from_the_reference() -> None:
    rng = np.random.default_rng(6)
    skeleton = Skeleton.standard(1.7)
    truth = quat.from_axis_angle(rng.normal(0.0, 0.5, (5, NUM_JOINTS, 3)))
    positions, _ = forward_kinematics(skeleton, truth, rng.normal(size=(5, 3)))
    estimated = positions_to_rotations(positions, skeleton.offsets)
    again, _ = forward_kinematics(skeleton, estimated, positions[:, 0])
    assert np.abs(again - positions).max() < 2e-3  # metres: the hips' and chest's weak prior costs ~0.3 mm
    # The positions fix every bone's direction; given each frame's true twists, the true rotations come back.
    for frame in range(len(truth)):
        recovered = positions_to_rotations(positions[frame : frame + 1], skeleton.offsets, reference_wxyz=truth[frame])
        assert joint_angle_error_deg(truth[frame : frame + 1], recovered).max() < 0.5
