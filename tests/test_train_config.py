"""Training settings have one home (conf/train/), profiles set only sizes, presentation never retrains."""

from __future__ import annotations

import inspect
import re

import pytest
import yaml
from omegaconf import OmegaConf

from mvvbench.base.paths import CONF_DIR
from mvvbench.base.stages import Stage
from mvvbench.experiments.common import cnn1_stage, container, training_config
from mvvbench.models.augment import Augmentation
from mvvbench.models.cnn1 import CNN1
from mvvbench.models.network import HistogramNetwork
from mvvbench.models.settings import PRESENTATION_KEYS
from mvvbench.models.train import network_kwargs
from mvvbench.models.trunk import AlexNetTrunk

SIZE_KEYS = {"arch", "conv_widths", "fc_widths", "epochs", "cnn2_epochs", "batch_size", "cnn2_batch_size"}
OTHER_VALUE = {"enable_progress_bar": False, "num_workers": 3, "checkpoint_every_epochs": 2}
ROM_FEATURES = Stage("features", "1", {"capture": "rom"}, {}, lambda inputs: {})


def _cnn1_digest(compose_config, *overrides: str) -> str:
    cfg = compose_config("run", ["profile=smoke", *overrides])
    return cnn1_stage(cfg, ROM_FEATURES, ["p01"]).digest


def test_presentation_keys_are_settings_of_the_train_config():
    defaults = OmegaConf.load(CONF_DIR / "train" / "default.yaml")
    assert set(PRESENTATION_KEYS) <= set(defaults) and set(OTHER_VALUE) == set(PRESENTATION_KEYS)


@pytest.mark.parametrize("key", PRESENTATION_KEYS)
def test_changing_a_presentation_setting_keeps_the_training_stage_digest(key, compose_config):
    assert _cnn1_digest(compose_config, f"train.{key}={OTHER_VALUE[key]}") == _cnn1_digest(compose_config)


def test_changing_a_computing_setting_changes_the_training_stage_digest(compose_config):
    assert _cnn1_digest(compose_config, "train.lr=0.5") != _cnn1_digest(compose_config)
    assert _cnn1_digest(compose_config, "train.epochs=3") != _cnn1_digest(compose_config)
    assert _cnn1_digest(compose_config, "train.threads=2") != _cnn1_digest(compose_config)


def test_training_stages_still_get_the_presentation_settings(compose_config):
    cfg = compose_config("run", ["profile=smoke", "train.enable_progress_bar=false", "train.num_workers=2"])
    stage = cnn1_stage(cfg, ROM_FEATURES, ["p01"])
    assert not set(PRESENTATION_KEYS) & set(stage.config["fit"]["train"])
    assert stage.display["train_presentation"]["enable_progress_bar"] is False
    assert stage.display["train_presentation"]["num_workers"] == 2


@pytest.mark.parametrize("profile", sorted(p.stem for p in (CONF_DIR / "profile").glob("*.yaml")))
def test_profiles_set_only_training_sizes(profile):
    text = yaml.safe_load((CONF_DIR / "profile" / f"{profile}.yaml").read_text())
    assert set(text.get("train", {})) <= SIZE_KEYS | set(PRESENTATION_KEYS)


def test_the_shared_train_config_leaves_exactly_the_sizes_to_the_profile():
    defaults = OmegaConf.load(CONF_DIR / "train" / "default.yaml")
    assert {key for key in defaults if OmegaConf.is_missing(defaults, key)} == SIZE_KEYS


def test_the_paper_profile_trains_with_the_papers_recipe(compose_config):
    paper = container(compose_config("run", ["profile=paper"]).train)
    assert (paper["norm"], paper["longitude_padding"], paper["dropout"]) == ("lrn", "zeros", 0.5)
    quick = container(compose_config("run", ["profile=quick"]).train)
    assert (quick["norm"], quick["longitude_padding"], quick["dropout"]) == ("batch", "circular", 0.0)


def test_the_networks_take_every_setting_from_the_config_and_default_none():
    for constructor in (HistogramNetwork.__init__, CNN1.__init__, AlexNetTrunk.__init__, Augmentation):
        defaulted = [p.name for p in inspect.signature(constructor).parameters.values() if p.default is not inspect.Parameter.empty]
        assert defaulted == [], f"{constructor.__qualname__} has code defaults {defaulted}"


@pytest.mark.parametrize("section", ["model", "train"])
def test_a_setting_missing_from_the_config_is_an_error_not_a_fallback(section, compose_config):
    sections = training_config(compose_config("run", ["profile=smoke"]))
    read = set()

    class Recording(dict):
        def __getitem__(self, key):
            read.add(key)
            return super().__getitem__(key)

        def get(self, key, default=None):
            raise AssertionError(f"{section}.{key} read with a fallback ({default!r})")

    network_kwargs({**sections, section: Recording(sections[section])}, in_channels=5)
    assert read, f"network_kwargs reads nothing of {section}"
    for key in sorted(read):
        with pytest.raises(KeyError, match=key):
            network_kwargs({**sections, section: {k: v for k, v in sections[section].items() if k != key}}, in_channels=5)


@pytest.mark.parametrize("node", ["model.network", "augment"])
def test_every_key_of_the_network_and_augment_nodes_is_a_required_argument(node, compose_config):
    """Both nodes go whole to their classes (``model.network`` through its ``_target_``): each key is an argument."""
    sections = training_config(compose_config("run", ["profile=smoke"]))

    def without(key: str) -> dict:
        if node == "augment":
            return {**sections, "augment": {k: v for k, v in sections["augment"].items() if k != key}}
        network = {k: v for k, v in sections["model"]["network"].items() if k != key}
        return {**sections, "model": {**sections["model"], "network": network}}

    keys = sections["augment"] if node == "augment" else sections["model"]["network"]
    CNN1(20, descriptor_layer="fc2", **network_kwargs(sections, in_channels=5))  # whole, they build
    for key in keys:
        with pytest.raises(Exception, match=re.escape(key)):
            CNN1(20, descriptor_layer="fc2", **network_kwargs(without(key), in_channels=5))
