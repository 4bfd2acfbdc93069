"""``mvvbench features CAPTURE output=PATH [overrides]``: a capture's feature set, from the cache."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from omegaconf import DictConfig, OmegaConf

if TYPE_CHECKING:
    from mvvbench.volume.features import FeatureSet


def run(cfg: DictConfig) -> Path:
    """Extract (or fetch from ``cache_dir``) the capture's features and write them to ``output``."""
    from mvvbench.base.executors import Executor
    from mvvbench.volume.features import FeatureSet, extract_features

    if OmegaConf.is_missing(cfg, "capture") or OmegaConf.is_missing(cfg, "output"):
        raise SystemExit("usage: mvvbench features CAPTURE output=PATH [representation=spatial|dft] [key=value ...]")
    if cfg.track:
        from mvvbench.base.console import require_reachable

        require_reachable(str(cfg.tracking_uri))  # before the features, not after them
    stored = extract_features(
        Path(cfg.capture),
        cfg.representation,
        cache_dir=Path(cfg.cache_dir),
        workers=cfg.workers,
        executor=Executor.from_config(cfg),
        chunk_frames=int(cfg.chunk_frames),
    )
    features = FeatureSet.load(stored)
    written = features.export(Path(cfg.output))
    print(f"features: {written} (from {stored})")
    measured = features.meta.get("fidelity", {})
    if measured:
        print("PVH against the studio's body: " + ", ".join(f"{name} {value:.4g}" for name, value in measured.items()))
    if cfg.track:
        _track(cfg, features)
    return written


def _track(cfg: DictConfig, features: FeatureSet) -> None:
    """One run in ``mvvbench-features`` per call: the capture, its representation, the PVH fidelity."""
    from mvvbench.base import tracking_store

    uri = str(cfg.tracking_uri)
    experiment_id = tracking_store.prepare_store(uri, Path(cfg.cache_dir) / "locks")["features"]
    client = tracking_store.client_for(uri)
    meta = features.meta
    capture = Path(meta["capture_path"])
    run = client.create_run(experiment_id, run_name=capture.stem, tags={tracking_store.TAG_CAPTURE: str(capture)})
    representation = meta["representation"]
    params = {
        "capture": str(capture),
        "capture_digest": meta["capture_digest"],
        "kind": representation["kind"],
        "dynthresh": str(representation["dynthresh"]).lower(),
        "bins": representation["bins"],
        "decode_reduction": meta["decode_reduction"],
        "profile": str(cfg.profile_name),
    }
    try:
        for key, value in params.items():
            client.log_param(run.info.run_id, key, value)
        for name, value in meta.get("fidelity", {}).items():
            client.log_metric(run.info.run_id, f"volume/{name}", float(value))
        client.log_dict(run.info.run_id, meta, "meta.json")
    except BaseException:
        client.set_terminated(run.info.run_id, "FAILED")
        raise
    client.set_terminated(run.info.run_id, "FINISHED")


def main(cfg: DictConfig) -> None:
    run(cfg)
