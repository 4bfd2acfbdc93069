"""Scale-out: synthesis and features on a local Ray cluster, CNN1/CNN2 with DDP over 2 CPU processes.

Each end-to-end test starts its own engine (a 2-CPU Ray cluster on loopback, 2 gloo ranks), so
they are marked slow.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from config_support import compose_config, representation
from lightning.pytorch.loggers import MLFlowLogger
from mlflow.tracking import MlflowClient
from omegaconf import DictConfig, OmegaConf

from mvvbench.base.executors import Executor
from mvvbench.capture import open_capture
from mvvbench.models.data import HistogramSet
from mvvbench.models.train import fit_cnn1, fit_cnn2
from mvvbench.studio import synthesise
from mvvbench.volume.features import ARRAYS, FeatureSet, extract_features

RAY = ["executor=ray", "ray.num_cpus=2"]
REPRESENTATION = ["histogram.bins=16", "decode.reduction=2"]  # conf/representation/spatial.yaml with these


@pytest.fixture(scope="module")
def one_process_capture(tmp_path_factory) -> Path:
    """The smoke ROM capture (60 frames) rendered in this process."""
    cfg = compose_config("synth", ["dataset=rom", "profile=smoke", "output=unused", "studio.workers=0"])
    (path,) = synthesise(cfg, tmp_path_factory.mktemp("one") / "rom.mcap")
    return path


@pytest.fixture
def ray_installed():
    """Ray (the ``cluster`` extra), checked after the test: a pool shuts down the cluster it started."""
    ray = pytest.importorskip("ray")
    yield
    assert not ray.is_initialized(), "a pool left the Ray cluster it started running"


@pytest.mark.slow
def test_ray_synth_writes_the_same_capture_as_one_process(one_process_capture, ray_installed, tmp_path) -> None:
    cfg = compose_config("synth", ["dataset=rom", "profile=smoke", "output=unused", "studio.workers=2", *RAY])
    (path,) = synthesise(cfg, tmp_path / "rom.mcap")
    with open_capture(one_process_capture) as alone, open_capture(path) as distributed:
        assert distributed.frame_count == alone.frame_count == 60
        for i in range(alone.frame_count):
            assert distributed.encoded_images(i) == alone.encoded_images(i), f"frame {i}"
        assert distributed.digest == alone.digest
    assert path.read_bytes() == one_process_capture.read_bytes()


@pytest.mark.slow
def test_ray_features_equal_one_process_array_for_array(one_process_capture, ray_installed, tmp_path) -> None:
    alone = FeatureSet.load(
        extract_features(
            one_process_capture, representation("spatial", REPRESENTATION), cache_dir=tmp_path / "a", workers=1, progress=False
        )
    )
    features = compose_config(
        "features",
        [
            f"capture={one_process_capture}",
            f"output={tmp_path / 'ray'}",
            "profile=smoke",
            f"cache_dir={tmp_path / 'b'}",
            "workers=2",
            "chunk_frames=4",
            "track=false",
            *RAY,
        ],
    )
    distributed = FeatureSet.load(
        extract_features(
            one_process_capture,
            representation("spatial", REPRESENTATION),
            cache_dir=features.cache_dir,
            workers=features.workers,
            executor=Executor.from_config(features),
            chunk_frames=features.chunk_frames,
            progress=False,
        )
    )
    assert (distributed.meta["executor"], distributed.meta["workers"]) == ("ray", 2)
    assert (alone.meta["executor"], alone.meta["workers"]) == ("local", 1)
    for name in (*ARRAYS, "fidelity"):
        ours = np.load(distributed.path / f"{name}.npy")
        reference = np.load(alone.path / f"{name}.npy")
        assert ours.dtype == reference.dtype and ours.shape == reference.shape, name
        assert ours.tobytes() == reference.tobytes(), name


@pytest.mark.slow
def test_features_cli_config_reaches_ray(one_process_capture, ray_installed, tmp_path) -> None:
    from mvvbench.volume.cli import run

    cfg = compose_config(
        "features",
        [
            f"capture={one_process_capture}",
            f"output={tmp_path / 'out.npz'}",
            "profile=smoke",
            f"cache_dir={tmp_path / 'c'}",
            "workers=2",
            "track=false",
            *RAY,
        ],
    )
    written = run(cfg)
    (stored,) = (tmp_path / "c").rglob("meta.json")
    assert written.is_file() and FeatureSet.load(stored.parent).meta["executor"] == "ray"


def _posed_frames(count: int, seed: int) -> HistogramSet:
    """(count, 5, 32, 32) histograms with a bright patch per pose class on noise; each class has its
    own joint positions (plus 2 cm of noise), so a network can beat the mean pose."""
    rng = np.random.default_rng(seed)
    classes = np.arange(count) % 20
    histograms = 0.2 * rng.random((count, 5, 32, 32), dtype=np.float32)
    for i, c in enumerate(classes):
        row, col = 8 * (c % 4), (c * 5) % 27
        histograms[i, c % 5, row : row + 6, col : col + 6] += 1.0
    poses = np.random.default_rng(99).normal(scale=0.3, size=(20, 21, 3))
    joints = poses[classes] + rng.normal(scale=0.02, size=(count, 21, 3))
    return HistogramSet(histograms, pose_class=classes, centroids=np.zeros((count, 3)), joint_positions=joints)


def _smoke_training(**train: object) -> DictConfig:
    """The smoke profile's CNN1 sections as `mvvbench run` composes them, no augmentation, CPU, 6 epochs."""
    cfg = compose_config("run", ["profile=smoke", "augment=none"])
    sections = {name: OmegaConf.to_container(cfg[name], resolve=True) for name in ("model", "augment", "train")}
    return OmegaConf.merge(sections, {"train": {"accelerator": "cpu", "epochs": 6, "threads": 1, **train}})


def test_executor_and_parallel_training_settings_are_checked(tmp_path) -> None:
    with pytest.raises(ValueError, match="executor must be one of local|ray"):
        Executor.from_config({"executor": "dask"})
    data = _posed_frames(40, seed=0)
    with pytest.raises(ValueError, match="train.devices=2 needs train.strategy=ddp"):
        fit_cnn1(data, None, _smoke_training(devices=2, strategy="auto"), checkpoint_dir=tmp_path / "a")
    with pytest.raises(ValueError, match="batch_size=33 does not split over train.devices=2"):
        fit_cnn1(data, None, _smoke_training(devices=2, strategy="ddp", batch_size=33), checkpoint_dir=tmp_path / "b")


@pytest.mark.slow
def test_ddp_on_two_processes_trains_cnn1_and_cnn2_as_well_as_one(tmp_path) -> None:
    data = _posed_frames(320, seed=0)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    results = {}
    for devices in (1, 2):
        cfg = _smoke_training(devices=devices, strategy="ddp")
        logger = MLFlowLogger(experiment_name=f"devices{devices}", tracking_uri=uri, artifact_location=str(tmp_path / "art"))
        cnn1 = fit_cnn1(data, None, cfg, checkpoint_dir=tmp_path / f"cnn1_{devices}", logger=logger)
        cnn2 = fit_cnn2(data, None, cfg, checkpoint_dir=tmp_path / f"cnn2_{devices}", init_from=cnn1)
        results[devices] = cnn1.training_summary, cnn2.training_summary
        assert (tmp_path / f"cnn1_{devices}" / "last.ckpt").is_file()
    for devices, (cnn1, cnn2) in results.items():
        assert cnn1["epochs"] == cnn2["epochs"] == 6, devices
        assert cnn1["train_accuracy"] > 0.4, (devices, cnn1)  # chance: 0.05 (one process: ~0.55)
        assert cnn2["train_mpjpe_mm"] < 0.85 * cnn2["train_mean_pose_mpjpe_mm"], (devices, cnn2)  # ~0.7
    client = MlflowClient(uri)
    (run,) = client.search_runs([client.get_experiment_by_name("devices2").experiment_id])  # rank 0's, shared
    assert run.data.metrics["train/final_train_accuracy"] == results[2][0]["train_accuracy"]
    steps = [m.step for m in client.get_metric_history(run.info.run_id, "train/loss")]
    assert len(steps) == len(set(steps)) > 0, steps  # one rank logs the curve
    (one_cnn1, one_cnn2), (two_cnn1, two_cnn2) = results[1], results[2]
    assert abs(one_cnn1["train_accuracy"] - two_cnn1["train_accuracy"]) < 0.15, (one_cnn1, two_cnn1)
    assert abs(one_cnn2["train_mpjpe_mm"] - two_cnn2["train_mpjpe_mm"]) < 0.15 * one_cnn2["train_mpjpe_mm"], (one_cnn2, two_cnn2)
