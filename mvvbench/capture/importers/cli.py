"""``mvvbench import``: the Hydra shell around ``import_capture`` (config ``conf/import.yaml``)."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from mvvbench.capture.importers.frame_size import SizeFit
from mvvbench.capture.importers.importer import GroundTruthSource, ImportSpec, import_capture


def spec_from_config(cfg: DictConfig) -> ImportSpec:
    """The composed ``import`` config -> an ImportSpec (paths as given, relative to the working directory)."""
    views = cfg.views if OmegaConf.is_list(cfg.views) or isinstance(cfg.views, list) else [cfg.views]
    bvh = cfg.bvh
    ground_truth = None
    if bvh.path:
        ground_truth = GroundTruthSource(
            Path(bvh.path), joint_map=bvh.joint_map, scale=bvh.scale, time_offset_s=float(bvh.time_offset_s), outside=bvh.outside
        )
    meta = cfg.metadata
    return ImportSpec(
        output=Path(cfg.output),
        views=[Path(v) for v in views],
        calibration=Path(cfg.calibration),
        calibration_format=cfg.calibration_format,
        qualisys_subpixels=float(cfg.qualisys_subpixels),
        frame_rate=cfg.frame_rate,
        start_frame=int(cfg.start_frame),
        max_frames=cfg.max_frames,
        image_format=cfg.image_format,
        jpeg_quality=int(cfg.jpeg_quality),
        ground_truth=ground_truth,
        dataset=meta.dataset,
        sequence=meta.sequence,
        performer=meta.performer,
        volume_min=tuple(meta.volume_min),
        volume_max=tuple(meta.volume_max),
        extra={str(k): str(v) for k, v in meta.extra.items()},
        progress=bool(cfg.progress),
        size_fit=SizeFit(str(cfg.size_mismatch), anchor=str(cfg.size_anchor), pad=str(cfg.size_pad)),
    )


def run(cfg: DictConfig) -> Path:
    """Import as the config says; returns the written capture's path."""
    return import_capture(spec_from_config(cfg))


def main(cfg: DictConfig) -> None:
    path = run(cfg)
    print(f"wrote {path}")
