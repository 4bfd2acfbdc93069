"""``mvvbench features CAPTURE output=PATH [overrides]``: a capture's feature set, from the cache."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf


def run(cfg: DictConfig) -> Path:
    """Extract (or fetch from ``cache_dir``) the capture's features and write them to ``output``."""
    from mvvbench.volume.features import FeatureSet, extract_features

    if OmegaConf.is_missing(cfg, "capture") or OmegaConf.is_missing(cfg, "output"):
        raise SystemExit("usage: mvvbench features CAPTURE output=PATH [representation=spatial|dft] [key=value ...]")
    stored = extract_features(
        Path(cfg.capture),
        cfg.representation,
        cache_dir=Path(cfg.cache_dir),
        workers=cfg.workers,
        chunk_frames=int(cfg.chunk_frames),
    )
    written = FeatureSet.load(stored).export(Path(cfg.output))
    print(f"features: {written} (from {stored})")
    return written


def main(cfg: DictConfig) -> None:
    run(cfg)
