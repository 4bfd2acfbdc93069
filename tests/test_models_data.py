"""Frames, splits and loaders: by performer (ROM) and by sequence (Ballet), over plain or mapped arrays."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from mvvbench.models.data import HistogramSet, make_loader, shell_statistics, split_by_performer, split_by_sequence


def frames(F: int = 30, seed: int = 0) -> HistogramSet:
    rng = np.random.default_rng(seed)
    return HistogramSet(
        rng.random((F, 5, 16, 16), dtype=np.float32),
        pose_class=rng.integers(-1, 20, F),
        centroids=rng.normal(size=(F, 3)),
        joint_positions=rng.normal(size=(F, 21, 3)),
        performer=np.array([f"p{i % 5}" for i in range(F)]),
        sequence=np.array([f"s{i % 3}" for i in range(F)]),
    )


def test_split_by_named_performers_holds_them_out_and_keeps_every_frame_once():
    data = frames()
    train, test = split_by_performer(data, ["p1", "p3"])
    assert set(data.performer[test.frames]) == {"p1", "p3"}
    assert not set(data.performer[train.frames]) & {"p1", "p3"}
    assert sorted(np.concatenate([train.frames, test.frames])) == list(range(len(data)))


def test_split_by_count_holds_out_the_last_names_and_unknown_names_are_refused():
    data = frames()
    _, test = split_by_sequence(data, 1)
    assert set(data.sequence[test.frames]) == {"s2"}
    with pytest.raises(ValueError, match=r"unknown performers \['nobody'\]"):
        split_by_performer(data, ["nobody"])
    with pytest.raises(ValueError, match="cannot hold out 5 of 5"):
        split_by_performer(data, 5)


def test_subsets_share_the_memory_mapped_histograms(tmp_path):
    path = tmp_path / "histograms.npy"
    np.save(path, frames().histograms)
    mapped = np.load(path, mmap_mode="r")
    data = HistogramSet(mapped, pose_class=np.zeros(len(mapped), dtype=int))
    subset = data.subset(np.array([3, 1]))
    assert subset.histograms is mapped
    np.testing.assert_array_equal(subset.read_histograms(np.array([0, 1])), mapped[[3, 1]])


def test_regression_batches_are_joint_positions_relative_to_the_centroid():
    data = frames()
    x, y = next(iter(make_loader(data, "regression", batch_size=8, shuffle=False)))
    assert x.shape == (8, 5, 16, 16) and x.dtype == torch.float32 and y.shape == (8, 21, 3)
    expected = data.joint_positions[:8] - data.centroids[:8, None, :]
    np.testing.assert_allclose(y.numpy(), expected, rtol=1e-6, atol=1e-6)


def test_shuffled_classification_loader_visits_every_labelled_frame_once():
    data = frames().labelled()
    assert (data.pose_class[data.frames] >= 0).all()
    torch.manual_seed(0)
    seen = [x for batch_x, _ in make_loader(data, "classification", batch_size=7, shuffle=True) for x in batch_x]
    assert len(seen) == len(data)
    first = sorted(float(x.sum()) for x in seen)
    assert np.allclose(first, sorted(float(data.histograms[f].sum()) for f in data.frames), rtol=1e-5)


def test_a_feature_set_missing_what_the_task_needs_is_named():
    features = SimpleNamespace(histograms=np.zeros((4, 5, 16, 16), np.float32), path="/cache/rom-features")
    data = HistogramSet.from_features(features)
    with pytest.raises(ValueError, match=r"/cache/rom-features: this task needs 'pose_class'"):
        make_loader(data, "classification", batch_size=2, shuffle=False)
    with pytest.raises(ValueError, match=r"expected joint_positions of shape \(4, 21, 3\)"):
        HistogramSet(features.histograms, joint_positions=np.zeros((4, 20, 3)))


def test_shell_statistics_are_per_shell_mean_and_std():
    data = frames()
    mean, std = shell_statistics(data)
    np.testing.assert_allclose(mean, data.histograms.mean(axis=(0, 2, 3)), rtol=1e-5)
    np.testing.assert_allclose(std, data.histograms.std(axis=(0, 2, 3)), rtol=1e-4)
