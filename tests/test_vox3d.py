"""VOX3D (mvvbench.models.vox3d): VOX's trunk as a pose classifier, its training, descriptor and files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from test_vox import (
    TINY_CUBE_NETWORK,
    one_thread,  # noqa: F401 (autouse: every test here on one torch thread)
)
from test_vox import tiny_config as vox_config

from mvvbench.models.vox import VoxNet, rotate_about_vertical, rotate_volume_about_vertical
from mvvbench.models.vox3d import (
    Vox3DNet,
    fit_vox3d,
    load_vox3d,
    save_vox3d,
    vox3d_class_scores,
    vox3d_descriptors,
    vox3d_model,
)

S = 16
CLASSES = 4


def labelled_cubes(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(count, 1, S, S, S) cubes of a vertical bar (the body) plus a blob whose height tells the class
    (an arm raised to one of CLASSES heights), at a random facing; and the (count,) classes."""
    rng = np.random.default_rng(seed)
    labels = np.arange(count) % CLASSES
    centres = np.arange(S) + 0.5
    x, y, z = np.meshgrid(centres, centres, centres, indexing="ij")
    cubes = np.zeros((count, 1, S, S, S), dtype=np.float32)
    for i, label in enumerate(labels):
        facing = rng.uniform(0, 2 * math.pi)
        arm = (S / 2 + 5 * math.cos(facing), S / 2 + 5 * math.sin(facing), 3 + 3 * label)
        body = ((x - S / 2) ** 2 + (y - S / 2) ** 2 < 4) & (z > 1) & (z < S - 2)
        blob = (x - arm[0]) ** 2 + (y - arm[1]) ** 2 + (z - arm[2]) ** 2 < 4
        cubes[i, 0] = (body | blob).astype(np.float32)
    return cubes, labels


def tiny_config(**vox3d) -> dict:
    return {
        "vox3d": {**TINY_CUBE_NETWORK, "dropout": 0.0, **vox3d},
        "train": vox_config()["train"],
    }


def test_vox3d_reads_voxs_trunk_into_a_pooled_descriptor_and_class_logits() -> None:
    net = Vox3DNet(channels=[4, 8, 16], num_classes=20, dropout=0.5).eval()
    cubes = torch.rand(3, 1, S, S, S)
    assert net.descriptor(cubes).shape == (3, 8 * 16) and net(cubes).shape == (3, 20)
    trunk = {k for k in VoxNet(channels=[4, 8, 16]).state_dict() if k.startswith(("stem.", "down."))}
    assert trunk and trunk <= set(net.state_dict()), "the same layers as VOX's encoder"
    with pytest.raises(ValueError, match="multiple of 4"):
        net(torch.rand(1, 1, 18, 18, 18))
    with pytest.raises(ValueError, match="num_classes >= 2"):
        Vox3DNet(channels=[4], num_classes=1, dropout=0.0)


def test_turning_a_volume_alone_is_turning_it_with_its_targets() -> None:
    cubes = torch.from_numpy(labelled_cubes(2, seed=1)[0])
    targets = torch.zeros(2, 1, 3)
    for angle in (math.pi / 2, 0.7):
        torch.testing.assert_close(rotate_volume_about_vertical(cubes, angle), rotate_about_vertical(cubes, targets, angle)[0])
    torch.testing.assert_close(rotate_volume_about_vertical(cubes, math.pi / 2), torch.rot90(cubes, 1, dims=(2, 3)), atol=1e-6, rtol=0)


def test_a_tiny_vox3d_learns_a_handful_of_frames_at_any_facing() -> None:
    cubes, labels = labelled_cubes(8, seed=2)
    torch.manual_seed(0)
    model = vox3d_model(tiny_config(yaw_deg=0.0)["vox3d"], num_classes=CLASSES)
    optimiser = torch.optim.AdamW(model.parameters(), lr=1e-2)
    batch = (torch.from_numpy(cubes), torch.from_numpy(labels))
    model.log = lambda *args, **kwargs: None  # no trainer attached
    model.train()
    for _ in range(60):
        loss = model.training_step(batch, 0)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    scores = vox3d_class_scores(model, cubes, progress=False)
    assert (scores.argmax(1) == labels).all()
    np.testing.assert_allclose(scores.sum(1), 1.0, atol=1e-9)


def test_fit_vox3d_records_its_config_resumes_and_its_saved_model_scores_the_same(tmp_path) -> None:
    cubes, labels = labelled_cubes(12, seed=3)
    cfg = tiny_config()
    model = fit_vox3d(cubes, labels, cfg, num_classes=CLASSES, checkpoint_dir=tmp_path / "ckpt")
    summary = json.loads((tmp_path / "ckpt" / "training_summary.json").read_text())
    assert summary == model.training_summary and summary["epochs"] == 2 and summary["train_frames"] == 12
    assert 0.0 <= summary["train_accuracy"] <= 1.0
    scores = vox3d_class_scores(model, cubes, progress=False)
    assert summary["train_accuracy"] == pytest.approx(np.mean(scores.argmax(1) == labels))
    loaded = load_vox3d(save_vox3d(model, tmp_path / "model.ckpt"))
    np.testing.assert_allclose(vox3d_class_scores(loaded, cubes, progress=False), scores, atol=1e-6)
    np.testing.assert_allclose(vox3d_descriptors(loaded, cubes, progress=False), vox3d_descriptors(model, cubes, progress=False), atol=1e-6)
    again = fit_vox3d(cubes, labels, cfg, num_classes=CLASSES, checkpoint_dir=tmp_path / "ckpt")
    np.testing.assert_allclose(vox3d_class_scores(again, cubes, progress=False), scores, atol=1e-6)  # resumed at its end
    with pytest.raises(ValueError, match="different config"):
        fit_vox3d(cubes, labels, tiny_config(lr=1e-3), num_classes=CLASSES, checkpoint_dir=tmp_path / "ckpt")
    with pytest.raises(ValueError, match=r"labels in \[0, 3\)"):
        fit_vox3d(cubes, labels, cfg, num_classes=3, checkpoint_dir=tmp_path / "other")
    with pytest.raises(ValueError, match="lacks"):
        fit_vox3d(cubes, labels, {"vox3d": {"epochs": 1}, "train": cfg["train"]}, num_classes=CLASSES, checkpoint_dir=tmp_path / "third")


def test_load_vox3d_refuses_another_networks_file(tmp_path) -> None:
    from mvvbench.models.vox_training import save_vox, vox_model

    vox = {
        "channels": [4, 8],
        "heatmap_stride": 1,
        "rotation_head": False,
        "yaw_deg": 0.0,
        "rotation_weight": 0.0,
        "heatmap_weight": 0.0,
        "heatmap_sigma": 1.0,
        **{
            k: v
            for k, v in tiny_config()["vox3d"].items()
            if k in ("optimizer", "lr", "momentum", "weight_decay", "scheduler", "warmup_epochs")
        },
    }
    path = save_vox(vox_model(vox, half_side_m=1.2), tmp_path / "vox.ckpt")
    with pytest.raises(ValueError, match="not a VOX3D checkpoint"):
        load_vox3d(path)
    with pytest.raises(FileNotFoundError, match="no such model file"):
        load_vox3d(tmp_path / "missing.ckpt")
