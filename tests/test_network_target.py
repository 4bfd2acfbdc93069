"""A descriptor network of another family plugs in through ``model.network._target_`` alone
(the contract: ``mvvbench.models.network``'s docstring)."""

import numpy as np
import pytest
import torch
from omegaconf import DictConfig, OmegaConf
from torch import nn

from mvvbench.base.config_checks import check
from mvvbench.experiments.common import training_config
from mvvbench.models import descriptors
from mvvbench.models.cnn1 import CNN1
from mvvbench.models.data import HistogramSet
from mvvbench.models.inference import predict_positions
from mvvbench.models.network import build_network
from mvvbench.models.train import fit_cnn1, fit_cnn2, load_model, network_kwargs, save_model


class LatitudeProfileNetwork(nn.Module):
    """Not a CNN: each shell's mean over longitude at ``rows`` latitudes (a profile a turn about +Z
    keeps), then two fully connected layers of ``fc_width``, the descriptor layers fc1 and fc2."""

    def __init__(self, *, in_channels: int, representation: str, fc_width: int, rows: int) -> None:
        super().__init__()
        self.in_channels, self.representation, self.fc_width = in_channels, representation, fc_width
        self.profile = nn.AdaptiveAvgPool2d((rows, 1))
        self.fc1 = nn.Sequential(nn.Linear(in_channels * rows, fc_width), nn.ReLU())
        self.fc2 = nn.Sequential(nn.Linear(fc_width, fc_width), nn.ReLU())

    def layers(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """(B, C, H, W) standardised histograms -> {"fc1", "fc2"}: (B, fc_width) each."""
        fc1 = self.fc1(torch.flatten(self.profile(x), 1))
        return {"fc1": fc1, "fc2": self.fc2(fc1)}

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(x)["fc2"]


class WithoutLayers(nn.Module):
    """Takes the benchmark's arguments but has no descriptor layers."""

    def __init__(self, *, in_channels: int, representation: str, fc_width: int) -> None:
        super().__init__()
        self.in_channels, self.fc_width = in_channels, fc_width


REGRESSION_SECTIONS = {"model": "regression_model", "augment": "augment", "train": "train"}  # as the REG cells take them
NODE = {"_target_": f"{__name__}.LatitudeProfileNetwork", "rows": 8}


def frames(F: int = 40, seed: int = 0) -> HistogramSet:
    """(F, 5, 32, 32) histograms of 20 classes, each a bright band whose shell and latitude the
    class sets, at a random longitude per frame; random joint positions and centroids."""
    rng = np.random.default_rng(seed)
    classes = np.arange(F) % 20
    histograms = 0.2 * rng.random((F, 5, 32, 32), dtype=np.float32)
    for i, c in enumerate(classes):
        col = rng.integers(0, 26)
        histograms[i, c % 5, 8 * (c % 4) : 8 * (c % 4) + 6, col : col + 6] += 1.0
    return HistogramSet(
        histograms, pose_class=classes, centroids=rng.normal(size=(F, 3)), joint_positions=rng.normal(scale=0.3, size=(F, 21, 3))
    )


def training(compose_config, epochs: int) -> DictConfig:
    """The smoke profile's sections on the CPU, with ``model.network`` and ``regression_model.network`` replaced by :data:`NODE`."""
    overrides = ["profile=smoke", "augment=da1", "train.accelerator=cpu", "train.threads=1", f"train.epochs={epochs}", "train.lr=1e-2"]
    cfg = compose_config("run", overrides)
    cfg.model.network = NODE
    cfg.regression_model.network = NODE
    return cfg


def test_a_network_of_another_family_trains_as_cnn1_and_cnn2_from_its_node_alone(tmp_path, compose_config):
    data, cfg = frames(), training(compose_config, epochs=40)
    cnn1 = fit_cnn1(data, None, cfg, checkpoint_dir=tmp_path / "cnn1")
    assert type(cnn1.trunk) is LatitudeProfileNetwork and cnn1.trunk.representation == "spatial"
    assert cnn1.head.in_features == cfg.model.fc and cnn1.training_summary["train_accuracy"] >= 0.9  # chance: 0.05
    fc2 = descriptors.extract(cnn1, data.histograms, progress=False)
    assert fc2.shape == (40, cfg.model.fc) and fc2.dtype == np.float32
    loaded = load_model(save_model(cnn1, tmp_path / "model.ckpt"))  # rebuilt from the node its hparams keep
    assert isinstance(loaded, CNN1) and type(loaded.trunk) is LatitudeProfileNetwork
    np.testing.assert_array_equal(descriptors.extract(loaded, data.histograms, progress=False), fc2)
    cfg.train.epochs = 2
    regression = {key: OmegaConf.to_container(cfg[node], resolve=True) for key, node in REGRESSION_SECTIONS.items()}
    cnn2 = fit_cnn2(data, None, regression, checkpoint_dir=tmp_path / "cnn2")
    assert predict_positions(cnn2, data.histograms, progress=False).shape == (40, 21, 3)


def test_the_node_names_a_module_class_and_leaves_the_benchmarks_arguments_alone():
    given = {"in_channels": 5, "representation": "spatial", "fc_width": 16}
    assert type(build_network(NODE, **given)) is LatitudeProfileNetwork
    with pytest.raises(ValueError, match=r"model.network sets \['fc_width'\]: the benchmark gives those"):
        build_network({**NODE, "fc_width": 32}, **given)
    with pytest.raises(ValueError, match="model.network must be a node"):
        build_network({"rows": 8}, **given)
    with pytest.raises(ValueError, match=r"built a WithoutLayers, not an nn.Module with layers\(\)"):
        build_network({"_target_": f"{__name__}.WithoutLayers"}, **given)


def test_a_model_file_of_its_own_on_another_search_path_composes_passes_the_checks_and_builds(tmp_path, compose_config):
    """The plug-in route: ``conf/model/<name>.yaml`` outside the package, picked with ``model=<name>``."""
    (tmp_path / "model").mkdir()
    (tmp_path / "model" / "latitude_profile.yaml").write_text(
        f"name: latitude_profile\nfc: ${{train.fc_widths[1]}}\nnum_classes: 20\ndescriptor_layer: fc2\n"
        f"network:\n  _target_: {NODE['_target_']}\n  rows: 8\n"
    )
    cfg = compose_config("run", ["profile=smoke", f"hydra.searchpath=[file://{tmp_path}]", "model=latitude_profile"])
    check(cfg)
    cnn1 = CNN1(20, descriptor_layer="fc2", **network_kwargs(training_config(cfg), in_channels=5))
    assert type(cnn1.trunk) is LatitudeProfileNetwork and cnn1.trunk.fc_width == cfg.train.fc_widths[1]
