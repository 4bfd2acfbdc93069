"""Stages both tables use: captured datasets, spherical-histogram features, CNN1, descriptors.

Every builder returns a :class:`~mvvbench.base.stages.Stage` (nothing runs until a
pipeline resolves it). Config subsets are plain resolved containers, so a stage's key changes
exactly when something that changes its output changes (progress bars and loader processes
are left out of training keys).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from mvvbench.base.stages import Dataset, Stage, StageInputs
from mvvbench.models.settings import computing_settings, presentation_settings
from mvvbench.volume.features import ARRAYS as FEATURE_ARRAYS


def container(node: Any) -> Any:
    """A resolved plain copy of a config node (dicts and lists), for keys and stage configs."""
    return OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node


def capture_files(path: str | Path) -> list[Path]:
    """The capture files of a dataset: ``path`` itself, or the sorted ``*.mcap`` in a directory."""
    path = Path(path).expanduser().resolve()
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise FileNotFoundError(f"{path}: no .mcap captures in this directory")
        return files
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such capture (run `mvvbench synth` or the main job first)")
    return [path]


def capture_datasets(path: str | Path) -> list[Dataset]:
    """One :class:`Dataset` per capture file, with the capture's content digest, named by the dataset the
    capture says it holds (``rom``; ``ballet/<sequence>`` for one of a folder's)."""
    from mvvbench.capture.reader import open_capture

    datasets = []
    for file in capture_files(path):
        with open_capture(file) as capture:
            digest, name = capture.digest, capture.metadata.dataset
        label = name if file == Path(path).expanduser().resolve() else f"{name}/{file.stem}"
        datasets.append(Dataset(label, file, digest))
    return datasets


def _extract(inputs: StageInputs) -> Path:
    from mvvbench.volume.features import extract_features

    config = inputs.config
    return Path(
        extract_features(
            inputs.paths["capture"],
            config["representation"],
            cache_dir=Path(config["cache_dir"]),
            workers=config["workers"],
            progress=config["progress"],
        )
    )


def features_stage(dataset: Dataset, representation: Mapping[str, Any], cache_dir: Path, *, workers: int | str, progress: bool) -> Stage:
    """Histograms of one capture; the volume stage caches them itself (by capture and config)."""
    return Stage(
        "features",
        "1",
        {"representation": dict(representation)},
        {"capture": dataset},
        _extract,
        stored=False,
        display={"cache_dir": str(cache_dir), "workers": workers, "progress": progress},
    )


def _concatenate(inputs: StageInputs) -> dict[str, int]:
    from mvvbench.volume.features import FeatureSet

    parts = [FeatureSet.load(inputs.paths[f"part{i:03d}"]) for i in range(len(inputs.paths))]
    out = inputs.work.out_dir
    frames = 0
    for name in FEATURE_ARRAYS:
        arrays = [np.asarray(getattr(part, name)) for part in parts]
        total = sum(len(a) for a in arrays)
        # The widest dtype of the parts: sequence names are strings of each part's own length.
        target = np.lib.format.open_memmap(
            out / f"{name}.npy", mode="w+", dtype=np.result_type(*arrays), shape=(total, *arrays[0].shape[1:])
        )
        start = 0
        for array in arrays:
            target[start : start + len(array)] = array
            start += len(array)
        target.flush()
        frames = total
    meta = {"parts": [str(inputs.paths[f"part{i:03d}"]) for i in range(len(parts))], "frames": frames}
    (out / "meta.json").write_text(json.dumps(meta, indent=2))
    return {"frames": frames}


def dataset_features(cfg: DictConfig, datasets: list[Dataset], cache_dir: Path) -> Stage:
    """The features of a dataset (``cfg.representation``); several captures (Ballet's
    sequences) are joined in file order."""
    representation = container(cfg.representation)
    workers, progress = cfg.experiment.feature_workers, bool(cfg.experiment.progress)
    parts = [features_stage(d, representation, cache_dir, workers=workers, progress=progress) for d in datasets]
    if len(parts) == 1:
        return parts[0]
    return Stage("features_joined", "2", {}, {f"part{i:03d}": p for i, p in enumerate(parts)}, _concatenate)


def load_features(path: Path) -> Any:
    """A feature folder as an object with the contract's arrays (memory-mapped where stored)."""
    from mvvbench.volume.features import FeatureSet

    meta = path / "meta.json"
    if meta.is_file() and "parts" in json.loads(meta.read_text()):
        return _JoinedFeatures(path)
    return FeatureSet.load(path)


class _JoinedFeatures:
    """The arrays :func:`_concatenate` wrote, with the FeatureSet attribute names."""

    def __init__(self, path: Path) -> None:
        self.path = path
        for name in FEATURE_ARRAYS:
            setattr(self, name, np.load(path / f"{name}.npy", mmap_mode="r", allow_pickle=False))


def training_config(cfg: DictConfig, model_key: str = "model") -> dict[str, Any]:
    """The ``model``, ``augment`` and ``train`` sections ``fit_cnn1``/``fit_cnn2`` take, less the
    presentation settings (a training stage's key: :func:`training_display` carries those)."""
    train = computing_settings(container(cfg.train))
    return {"model": container(cfg[model_key]), "augment": container(cfg.augment), "train": train}


def training_display(cfg: DictConfig) -> dict[str, Any]:
    """What a training stage is given beside its key: progress, and ``train``'s presentation settings
    (its progress bar only where ``experiment.progress`` allows bars at all)."""
    progress = bool(cfg.experiment.progress)
    presentation = presentation_settings(container(cfg.train))
    presentation["enable_progress_bar"] = progress and bool(presentation["enable_progress_bar"])
    return {"progress": progress, "train_presentation": presentation}


def fit_sections(config: Mapping[str, Any]) -> dict[str, Any]:
    """A training stage's ``fit`` sections with its presentation settings put back (what ``fit_cnn*`` take)."""
    return {**config["fit"], "train": {**config["fit"]["train"], **config["train_presentation"]}}


def _fit_cnn1(inputs: StageInputs) -> dict[str, Any]:
    from mvvbench.models.data import HistogramSet, split_by_performer
    from mvvbench.models.train import fit_cnn1, save_model

    config = inputs.config
    features = load_features(inputs.paths["features"])
    data = HistogramSet.from_features(features, source=str(inputs.paths["features"]))
    train, _ = split_by_performer(data, list(config["held_out"]))
    model = fit_cnn1(train, None, fit_sections(config), checkpoint_dir=inputs.work.checkpoint_dir, logger=inputs.logger)
    save_model(model, inputs.work.out_dir / "model.ckpt")
    write_training_summary(inputs.work.out_dir, model)
    return {"train_frames": len(train.labelled())}


def write_training_summary(out_dir: Path, model: Any) -> None:
    """The trained network's final training figures (``models.train.training_summary``) beside its weights."""
    from mvvbench.models.train import SUMMARY_FILE

    (out_dir / SUMMARY_FILE).write_text(json.dumps(model.training_summary, indent=2))


def capture_label_names(dataset: Dataset, field_name: str) -> list[str]:
    """The sorted distinct ``performer`` or ``sequence`` labels of a capture's frames."""
    from mvvbench.capture.reader import open_capture

    with open_capture(dataset.path) as capture:
        return sorted({getattr(label, field_name) for label in capture.labels() if getattr(label, field_name)})


def rom_held_out(cfg: DictConfig, rom: Dataset, fold: int | str | None = None) -> list[str]:
    """The ROM performers a fold holds out (``experiment.fold`` unless ``fold`` is given; ``paper``:
    the last ``experiment.rom_test_performers``; a number: one of ``experiment.rom_folds`` groups)."""
    from mvvbench.models.data import held_out_names

    fold = cfg.experiment.fold if fold is None else fold
    names = capture_label_names(rom, "performer")
    return held_out_names(names, fold, int(cfg.experiment.rom_folds), int(cfg.experiment.rom_test_performers))


def cnn1_stage(cfg: DictConfig, rom_features: Stage, held_out: list[str]) -> Stage:
    """CNN1 trained on the ROM performers other than ``held_out`` (names)."""
    config = {"fit": training_config(cfg), "held_out": sorted(held_out)}
    return Stage("cnn1", "3", config, {"features": rom_features}, _fit_cnn1, trains=True, display=training_display(cfg))


def _descriptors(inputs: StageInputs) -> dict[str, Any]:
    from mvvbench.models.descriptors import extract
    from mvvbench.models.train import load_model

    model = load_model(inputs.paths["cnn1"] / "model.ckpt")
    features = load_features(inputs.paths["features"])
    descriptors = extract(model, features.histograms, inputs.config["layer"], progress=inputs.config["progress"])
    np.save(inputs.work.out_dir / "descriptors.npy", descriptors.astype(np.float32))
    return {"shape": list(descriptors.shape)}


def descriptors_stage(cfg: DictConfig, cnn1: Stage, features: Stage) -> Stage:
    """CNN1's descriptors (``model.descriptor_layer``) of every frame of ``features``."""
    config = {"layer": str(cfg.model.descriptor_layer)}
    display = {"progress": bool(cfg.experiment.progress)}
    return Stage("descriptors", "1", config, {"cnn1": cnn1, "features": features}, _descriptors, display=display)


def write_metrics(out_dir: Path, metrics: Mapping[str, float]) -> None:
    """The evaluation stage's ``metrics.json`` (floats only)."""
    (out_dir / "metrics.json").write_text(json.dumps({k: float(v) for k, v in metrics.items()}, indent=2))
