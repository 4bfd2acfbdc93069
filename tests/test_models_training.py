"""CNN1/CNN2 training: learning, seeding, resuming, descriptors, CNN1 -> CNN2 initialisation."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from lightning.pytorch.callbacks import Callback
from lightning.pytorch.loggers import CSVLogger
from omegaconf import OmegaConf

from mvvbench.base.paths import CONF_DIR
from mvvbench.models import descriptors
from mvvbench.models.cnn1 import CNN1
from mvvbench.models.cnn2 import CNN2
from mvvbench.models.data import HistogramSet
from mvvbench.models.inference import predict_class_scores, predict_positions
from mvvbench.models.train import SUMMARY_FILE, fit_cnn1, fit_cnn2, load_model, network_kwargs, save_model
from mvvbench.models.trunk import AlexNetTrunk

TRAIN_DEFAULTS = OmegaConf.load(CONF_DIR / "train" / "default.yaml")  # the one home of the training settings


def config(epochs=2, augment="none", seed=0, lr=3e-3, dropout=0.0, **train):
    """A small network's sections: the packaged training settings with test sizes and overrides."""
    sizes = {
        "arch": "small",
        "conv_widths": [8, 16, 16, 16, 16],
        "fc_widths": [32, 64],
        "epochs": epochs,
        "cnn2_epochs": None,
        "cnn2_batch_size": None,
    }
    return OmegaConf.create(
        {
            "model": {
                "fc": 64,
                "num_classes": 20,
                "descriptor_layer": "fc2",
                "network": {
                    "_target_": "mvvbench.models.trunk.AlexNetTrunk",
                    "arch": "small",
                    "conv_widths": [8, 16, 16, 16, 16],
                    "dropout": dropout,
                    "norm": "lrn",
                    "longitude_padding": "zeros",
                },
            },
            "augment": {"name": augment, "noise_std": 0.1, "blur_sigma_min_deg": 0.0, "blur_sigma_max_deg": 10.0},
            "train": OmegaConf.merge(
                TRAIN_DEFAULTS,
                sizes,
                {
                    "seed": seed,
                    "batch_size": 16,
                    "lr": lr,
                    "weight_decay": 0.0,
                    "scheduler": "none",
                    "accelerator": "cpu",
                    "deterministic": True,
                    "enable_progress_bar": False,
                    "threads": 1,
                    **train,
                },
            ),
        }
    )


def untrained_cnn2(fc_width: int = 64) -> CNN2:
    """An untrained CNN2 of :func:`config`'s shape at ``fc_width``."""
    sections = {name: OmegaConf.to_container(node, resolve=True) for name, node in config().items()}
    return CNN2(**{**network_kwargs(sections, in_channels=5), "fc_width": fc_width})


def frames(F=32, width=32, seed=0):
    """(F, 5, 32, width) histograms whose class shows as a bright patch (shell, row, column set by
    the class) on noise, with random joint positions and centroids."""
    rng = np.random.default_rng(seed)
    classes = np.arange(F) % 20
    histograms = 0.2 * rng.random((F, 5, 32, width), dtype=np.float32)
    for i, c in enumerate(classes):
        row, col = 8 * (c % 4), (c * 5) % (width - 5)
        histograms[i, c % 5, row : row + 6, col : col + 6] += 1.0
    return HistogramSet(
        histograms, pose_class=classes, centroids=rng.normal(size=(F, 3)), joint_positions=rng.normal(scale=0.3, size=(F, 21, 3))
    )


def logged(logger: CSVLogger) -> list[dict[str, str]]:
    with open(Path(logger.log_dir) / "metrics.csv") as f:
        return list(csv.DictReader(f))


class StopAfterEpoch(Callback):
    """Simulates a killed job: fails at the end of ``epoch`` before it is checkpointed."""

    def __init__(self, epoch):
        self.epoch = epoch

    def on_train_epoch_end(self, trainer, pl_module):
        if trainer.current_epoch == self.epoch:
            raise RuntimeError("killed")


def test_cnn1_overfits_a_tiny_batch(tmp_path):
    data = frames(F=16)
    model = fit_cnn1(data, None, config(epochs=30), checkpoint_dir=tmp_path)
    scores = predict_class_scores(model, data.histograms, progress=False)
    assert scores.shape == (16, 20) and np.allclose(scores.sum(axis=1), 1.0, atol=1e-5)
    assert (scores.argmax(axis=1) == data.pose_class).all()


def test_cnn2_overfits_a_tiny_batch_in_centroid_relative_metres(tmp_path):
    data = frames(F=16)
    model = fit_cnn2(data, None, config(epochs=60), checkpoint_dir=tmp_path)
    relative = data.joint_positions - data.centroids[:, None]
    estimate = predict_positions(model, data.histograms, progress=False)
    assert estimate.shape == (16, 21, 3)
    assert np.linalg.norm(estimate - relative, axis=-1).mean() < 0.3 * np.linalg.norm(relative, axis=-1).mean()
    world = predict_positions(model, data.histograms, centroids=data.centroids, progress=False)
    np.testing.assert_allclose(world, estimate + data.centroids[:, None].astype(np.float32), atol=1e-6)


def test_same_seed_gives_the_same_metrics_and_another_seed_does_not(tmp_path):
    data, val = frames(), frames(F=16, seed=1)
    runs = {}
    for name, seed in [("a", 0), ("b", 0), ("c", 1)]:
        logger = CSVLogger(tmp_path / "logs", name=name)
        fit_cnn1(data, val, config(augment="da2", seed=seed, dropout=0.5), checkpoint_dir=tmp_path / name, logger=logger)
        runs[name] = logged(logger)
    assert {"train/loss", "train/accuracy", "train/val_loss", "train/val_accuracy"} <= set(runs["a"][0])
    assert runs["a"] == runs["b"]
    assert runs["a"] != runs["c"]


@pytest.mark.parametrize(
    ("every", "killed_in", "redone"),
    [(1, 1, [1, 2]), (2, 3, [2, 3, 4])],  # every 2: epochs 0-1 are on disk, epoch 2 was not checkpointed
)
def test_a_killed_run_resumes_from_its_last_checkpoint_and_ends_as_an_uninterrupted_run(tmp_path, every, killed_in, redone):
    data, val = frames(), frames(F=16, seed=1)
    cfg = config(epochs=5 if every > 1 else 3, augment="da2", dropout=0.5, checkpoint_every_epochs=every)
    uninterrupted = fit_cnn1(data, val, cfg, checkpoint_dir=tmp_path / "straight")
    with pytest.raises(RuntimeError, match="killed"):
        fit_cnn1(data, val, cfg, checkpoint_dir=tmp_path / "killed", callbacks=[StopAfterEpoch(killed_in)])
    logger = CSVLogger(tmp_path / "logs", name="resumed")
    resumed = fit_cnn1(data, val, cfg, checkpoint_dir=tmp_path / "killed", logger=logger)
    assert sorted({int(row["epoch"]) for row in logged(logger)}) == redone
    for (name, a), b in zip(uninterrupted.state_dict().items(), resumed.state_dict().values()):
        assert torch.equal(a, b), name


def test_the_last_epoch_is_checkpointed_whatever_the_interval(tmp_path):
    fit_cnn1(frames(), None, config(epochs=3, checkpoint_every_epochs=5), checkpoint_dir=tmp_path)
    saved = torch.load(tmp_path / "last.ckpt", map_location="cpu", weights_only=True)
    assert saved["epoch"] == 2 and sorted(p.name for p in tmp_path.glob("epoch=*.ckpt")) == ["epoch=002.ckpt"]


def test_a_checkpoint_dir_of_another_config_is_refused(tmp_path):
    fit_cnn1(frames(), None, config(epochs=1), checkpoint_dir=tmp_path)
    with pytest.raises(ValueError, match="trained with a different config .*'train'"):
        fit_cnn1(frames(), None, config(epochs=1, lr=1e-2), checkpoint_dir=tmp_path)


def test_validation_sees_no_augmentation(tmp_path):
    data = frames()
    logger = CSVLogger(tmp_path / "logs")
    model = fit_cnn1(data, data, config(epochs=1, augment="da2", noise_std=1.0), checkpoint_dir=tmp_path / "c", logger=logger)
    val_loss = float(next(row["train/val_loss"] for row in logged(logger) if row["train/val_loss"]))
    with torch.no_grad():
        logits = model(torch.from_numpy(data.histograms))
        loss = torch.nn.functional.cross_entropy(logits, torch.from_numpy(data.pose_class)).item()
    assert val_loss == pytest.approx(loss, rel=1e-5)


def test_descriptor_layer_choice_and_batching(tmp_path):
    data = frames(F=20)
    model = fit_cnn1(data, None, config(epochs=1, dropout=0.5), checkpoint_dir=tmp_path)
    with torch.no_grad():
        layers = model.trunk.layers(model.standardise(torch.from_numpy(data.histograms)))
    fc2 = descriptors.extract(model, data.histograms, batch_size=7, progress=False)
    fc1 = descriptors.extract(model, data.histograms, layer="fc1", batch_size=20, progress=False)
    assert fc2.dtype == np.float32 and fc2.shape == fc1.shape == (20, 64)
    np.testing.assert_allclose(fc2, layers["fc2"].numpy(), atol=1e-6)  # default layer fc2, eval mode
    np.testing.assert_allclose(fc1, layers["fc1"].numpy(), atol=1e-6)
    model.descriptor_layer = "fc1"
    np.testing.assert_allclose(descriptors.extract(model, data.histograms, progress=False), fc1, atol=1e-6)
    with pytest.raises(ValueError, match="unknown descriptor layer 'fc3'"):
        descriptors.extract(model, data.histograms, layer="fc3")


def test_cnn2_starts_from_cnn1s_trunk_and_refuses_another_shape(tmp_path):
    data = frames()
    cnn1 = fit_cnn1(data, None, config(epochs=1), checkpoint_dir=tmp_path / "cnn1")
    cnn2 = untrained_cnn2()
    cnn2.init_from(cnn1)
    for a, b in zip(cnn1.trunk.state_dict().values(), cnn2.trunk.state_dict().values()):
        assert torch.equal(a, b)
    assert torch.equal(cnn2.input_std, cnn1.input_std) and cnn2.head.out_features == 63
    with pytest.raises(ValueError, match="cannot initialise CNN2"):
        untrained_cnn2(fc_width=32).init_from(cnn1)
    trained = fit_cnn2(data, None, config(epochs=1), checkpoint_dir=tmp_path / "cnn2", init_from=cnn1)
    assert isinstance(trained, CNN2)


def test_dft_histograms_train_with_da1_skipped(tmp_path):
    data = frames(width=17)
    with pytest.warns(UserWarning, match="DA1's roll is skipped"):
        model = fit_cnn1(data, None, config(epochs=1, augment="da1"), checkpoint_dir=tmp_path)
    assert descriptors.extract(model, data.histograms, progress=False).shape == (32, 64)


def test_saved_model_loads_back_with_its_standardisation(tmp_path):
    data = frames()
    model = fit_cnn1(data, None, config(epochs=1), checkpoint_dir=tmp_path / "c")
    loaded = load_model(save_model(model, tmp_path / "model.ckpt"))
    assert isinstance(loaded, CNN1) and torch.equal(loaded.input_mean, model.input_mean)
    np.testing.assert_array_equal(
        descriptors.extract(loaded, data.histograms, progress=False), descriptors.extract(model, data.histograms, progress=False)
    )
    assert isinstance(load_model(tmp_path / "c" / "last.ckpt"), CNN1)


@pytest.mark.parametrize("profile", ["smoke", "quick", "paper"])
@pytest.mark.parametrize("model_key", ["model", "regression_model"])  # CNN1, and CNN2 as the REG cells take it
def test_profile_and_group_configs_compose_into_a_network(profile, model_key, compose_config):
    from mvvbench.experiments.common import training_config

    cfg = compose_config("run", ["augment=da2", f"profile={profile}"])
    kwargs = network_kwargs(training_config(cfg, model_key), in_channels=5)
    assert kwargs["fc_width"] == cfg.train.fc_widths[1]
    assert kwargs["descriptor_network"]["arch"] == ("paper" if profile == "paper" else "small")
    net = CNN1(20, descriptor_layer="fc2", **kwargs) if model_key == "model" else CNN2(**kwargs)
    assert isinstance(net.trunk, AlexNetTrunk) and net.trunk.spec.nominal_input in (64, 227)
    assert net.head.in_features == net.trunk.fc_width == cfg.train.fc_widths[1]


def rotated_patterns(F=80, seed=0):
    """(F, 5, 32, 32) histograms of 20 classes, each a bright patch whose shell and latitude band
    the class sets, at a random longitude per frame: separable, and only by what a rotation
    about the vertical axis (DA1's roll) keeps."""
    rng = np.random.default_rng(seed)
    classes = np.arange(F) % 20
    histograms = 0.2 * rng.random((F, 5, 32, 32), dtype=np.float32)
    for i, c in enumerate(classes):
        row, col = 8 * (c // 5), rng.integers(0, 32)
        histograms[i, c % 5, row : row + 6] += np.roll(np.r_[np.ones(6), np.zeros(26)], col).astype(np.float32)
    return HistogramSet(histograms, pose_class=classes)


def test_cnn1_with_batch_norm_fits_rotated_patterns_under_da2_to_high_training_accuracy(tmp_path):
    data = rotated_patterns()
    cfg = config(epochs=25, augment="da2", lr=3e-3, warmup_epochs=1, scheduler="cosine")
    cfg.model.network.norm = "batch"
    model = fit_cnn1(data, None, cfg, checkpoint_dir=tmp_path)
    assert model.training_summary["train_accuracy"] >= 0.95


def test_every_epoch_logs_train_prefixed_loss_and_accuracy_for_training_and_validation(tmp_path):
    logger = CSVLogger(tmp_path / "logs")
    fit_cnn1(frames(), frames(F=16, seed=1), config(epochs=3), checkpoint_dir=tmp_path / "c", logger=logger)
    rows = logged(logger)
    for name in ("train/loss", "train/accuracy", "train/val_loss", "train/val_accuracy"):
        assert sorted(int(row["epoch"]) for row in rows if row.get(name)) == [0, 1, 2], name


def test_cnn2_logs_train_prefixed_mpjpe_for_training_and_validation(tmp_path):
    logger = CSVLogger(tmp_path / "logs")
    fit_cnn2(frames(), frames(F=16, seed=1), config(epochs=2), checkpoint_dir=tmp_path / "c", logger=logger)
    names = set(logged(logger)[0])
    assert {"train/loss", "train/mpjpe_mm", "train/val_loss", "train/val_mpjpe_mm"} <= names


def test_training_summary_is_written_and_scores_the_unaugmented_training_frames(tmp_path):
    data, val = frames(), frames(F=16, seed=1)
    logger = CSVLogger(tmp_path / "logs")
    model = fit_cnn1(data, val, config(epochs=2, augment="da2", noise_std=1.0), checkpoint_dir=tmp_path / "c", logger=logger)
    summary = json.loads((tmp_path / "c" / SUMMARY_FILE).read_text())
    assert SUMMARY_FILE == "training_summary.json" and summary == model.training_summary
    assert summary["task"] == "classification" and summary["epochs"] == 2
    assert (summary["train_frames"], summary["val_frames"]) == (32, 16)
    for histograms, classes, prefix in ((data.histograms, data.pose_class, "train_"), (val.histograms, val.pose_class, "val_")):
        scores = predict_class_scores(model, histograms, progress=False)
        assert summary[prefix + "accuracy"] == pytest.approx(float((scores.argmax(axis=1) == classes).mean()))
        loss = -np.log(scores[np.arange(len(classes)), classes]).mean()
        assert summary[prefix + "loss"] == pytest.approx(loss, rel=1e-4)
    final = [row for row in logged(logger) if row.get("train/final_train_accuracy")]
    assert len(final) == 1 and float(final[0]["train/final_train_accuracy"]) == pytest.approx(summary["train_accuracy"])


def test_training_summary_without_validation_has_no_validation_figures(tmp_path):
    model = fit_cnn1(frames(), None, config(epochs=1), checkpoint_dir=tmp_path)
    assert not any(key.startswith("val_") for key in model.training_summary)


def test_cnn2_summary_compares_its_mpjpe_with_the_mean_training_pose(tmp_path):
    data = frames(F=16)
    model = fit_cnn2(data, data, config(epochs=60), checkpoint_dir=tmp_path)
    summary = model.training_summary
    relative = data.joint_positions - data.centroids[:, None]
    estimate = predict_positions(model, data.histograms, progress=False)
    assert summary["task"] == "regression"
    assert summary["train_mpjpe_mm"] == pytest.approx(1000 * np.linalg.norm(estimate - relative, axis=-1).mean(), rel=1e-4)
    mean_pose = 1000 * np.linalg.norm(relative.mean(axis=0) - relative, axis=-1).mean()
    assert summary["train_mean_pose_mpjpe_mm"] == pytest.approx(mean_pose, rel=1e-4)
    assert summary["val_mpjpe_mm"] == pytest.approx(summary["train_mpjpe_mm"])
    assert summary["train_mpjpe_mm"] < 0.5 * summary["train_mean_pose_mpjpe_mm"]
    assert summary["train_loss"] == pytest.approx(np.mean((estimate - relative) ** 2), rel=1e-3)


def test_a_resumed_finished_run_returns_the_same_summary(tmp_path):
    first = fit_cnn1(frames(), None, config(epochs=2), checkpoint_dir=tmp_path).training_summary
    (tmp_path / SUMMARY_FILE).unlink()
    again = fit_cnn1(frames(), None, config(epochs=2), checkpoint_dir=tmp_path).training_summary
    assert again == first and json.loads((tmp_path / SUMMARY_FILE).read_text()) == first


class LearningRates(Callback):
    def __init__(self):
        self.rates = []

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        self.rates.append(trainer.optimizers[0].param_groups[0]["lr"])


def test_warmup_ramps_the_learning_rate_linearly_then_cosine_decays_it_towards_zero(tmp_path):
    rates = LearningRates()  # 32 frames in batches of 16: 2 steps per epoch
    fit_cnn1(frames(), None, config(epochs=4, lr=1e-2, scheduler="cosine", warmup_epochs=1), checkpoint_dir=tmp_path, callbacks=[rates])
    np.testing.assert_allclose(rates.rates[:2], [5e-3, 1e-2])
    decay = rates.rates[2:]
    assert len(decay) == 6 and all(a > b for a, b in zip(decay, decay[1:])) and decay[-1] < 0.1 * 1e-2


def test_cnn2_regresses_standardised_targets_and_answers_in_metres(tmp_path):
    data = frames(F=16)
    relative = data.joint_positions - data.centroids[:, None]
    cnn2 = untrained_cnn2()
    cnn2.set_target_statistics(relative)
    offset = cnn2.target_offset.numpy()
    np.testing.assert_allclose(offset[:, :2], 0.0)  # DA1's turns about +Z leave no mean x, y
    np.testing.assert_allclose(offset[:, 2], relative[..., 2].mean(axis=0), atol=1e-6)
    assert cnn2.target_scale.item() == pytest.approx(np.sqrt(((relative - offset) ** 2).mean()), rel=1e-5)
    with torch.no_grad():
        torch.nn.init.zeros_(cnn2.head.weight)
        torch.nn.init.zeros_(cnn2.head.bias)
        np.testing.assert_allclose(
            cnn2(torch.from_numpy(data.histograms)).numpy(), np.broadcast_to(offset, (16, 21, 3)), atol=1e-6
        )  # a zero head answers the offset pose, in metres
    trained = fit_cnn2(data, None, config(epochs=1), checkpoint_dir=tmp_path)
    np.testing.assert_allclose(trained.target_offset.numpy(), offset, atol=1e-6)
    loaded = load_model(save_model(trained, tmp_path / "model.ckpt"))
    assert torch.equal(loaded.target_scale, trained.target_scale)


def test_a_cnn2_saved_before_target_standardisation_loads_as_raw_metres(tmp_path):
    path = save_model(untrained_cnn2(), tmp_path / "model.ckpt")
    saved = torch.load(path, weights_only=True)
    del saved["state_dict"]["target_offset"], saved["state_dict"]["target_scale"]
    torch.save(saved, path)
    loaded = load_model(path)
    assert loaded.target_scale.item() == 1.0 and not loaded.target_offset.any()


def test_a_model_saved_before_the_network_node_is_refused_by_name(tmp_path):
    path = save_model(untrained_cnn2(), tmp_path / "model.ckpt")
    saved = torch.load(path, weights_only=True)
    del saved["hyper_parameters"]["descriptor_network"]
    torch.save(saved, path)
    with pytest.raises(ValueError, match="a CNN2 saved before the network had its model.network node; retrain it"):
        load_model(path)


def test_paper_profile_keeps_the_papers_network_and_training(compose_config):

    cfg = compose_config("run", ["model=cnn1", "augment=da2", "profile=paper"])
    sections = {k: OmegaConf.to_container(cfg[k], resolve=True) for k in ("model", "augment", "train")}
    net = CNN1(20, descriptor_layer="fc2", **network_kwargs(sections, in_channels=5))
    assert sum(isinstance(m, torch.nn.LocalResponseNorm) for m in net.trunk.features) == 2
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in net.trunk.modules())
    assert net.trunk.longitude_padding == "zeros" and net.trunk.fc1[0].p == net.trunk.fc2[0].p == 0.5
    assert (cfg.train.epochs, cfg.train.batch_size, cfg.train.cnn2_epochs, cfg.train.cnn2_batch_size) == (
        100,
        200,
        None,
        None,
    )  # sec. 3.2.1


def test_cnn2_trains_for_cnn2_epochs_at_cnn2_batch_size_where_a_profile_sets_them(tmp_path):
    model = fit_cnn2(frames(F=32), None, config(epochs=3, cnn2_epochs=1, cnn2_batch_size=8), checkpoint_dir=tmp_path)
    assert model.training_summary["epochs"] == 1
    saved = torch.load(tmp_path / "last.ckpt", map_location="cpu", weights_only=True)
    assert saved["global_step"] == 32 // 8, "one epoch of 32 frames in batches of 8"


def _weights(model: torch.nn.Module) -> dict[str, np.ndarray]:
    return {name: tensor.detach().cpu().numpy().copy() for name, tensor in model.state_dict().items()}


@pytest.mark.parametrize("process_threads", [1, 2])
def test_cnn1_fits_the_same_weights_whatever_threads_the_process_has(tmp_path, process_threads):
    """The fit computes on train.threads threads, not on what the machine or the launcher left set
    (on this network one fit at train.threads=2 ends up to 7e-7 away from one at 1: the count matters)."""
    data = frames(F=48)
    reference = _weights(fit_cnn1(data, None, config(epochs=2, augment="da2", threads=1), checkpoint_dir=tmp_path / "reference"))
    before = torch.get_num_threads()
    torch.set_num_threads(process_threads)
    try:
        model = fit_cnn1(data, None, config(epochs=2, augment="da2", threads=1), checkpoint_dir=tmp_path / "fit")
        assert torch.get_num_threads() == process_threads  # the fit gives the process its count back
    finally:
        torch.set_num_threads(before)
    weights = _weights(model)
    assert all(np.array_equal(weights[name], reference[name]) for name in reference)


def test_training_threads_are_a_count():
    with pytest.raises(ValueError, match="train.threads"):
        fit_cnn1(frames(F=8), None, config(threads=0), checkpoint_dir="unused")
