"""The representation config (``conf/representation/*.yaml``) as a checked, frozen dataclass."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from mvvbench.volume.histogram import SAMPLINGS, SPACINGS
from mvvbench.volume.hull import FUSIONS, OUTSIDE_POLICIES
from mvvbench.volume.mattes import BACKGROUND_MODELS, MATTE_SOURCES
from mvvbench.volume.projection import REDUCTIONS
from mvvbench.volume.threshold import GRIDS

KINDS = ("spatial", "dft")


@dataclass(frozen=True)
class RepresentationConfig:
    """Every tunable of the volume stage; the YAML files document each one."""

    name: str = "spatial"
    kind: str = "spatial"
    voxel_size_m: float = 0.05
    matte_source: str = "blue_dominance"
    key_black: float | str | None = "auto"
    key_softness: float = 0.12
    key_margin: float = 0.05
    key_dark: float = 30.0
    background_model: str = "median"
    background_frames: int = 25
    difference_scale: float = 25.0
    decode_reduction: int | str = "auto"
    min_pixels_per_voxel: float = 1.0
    fusion: str = "product"
    outside: str = "zero"
    coarse_to_fine: bool = True
    cell: int = 4
    min_occupancy: float = 1e-4
    bins: int = 32
    shells: int = 5
    r_max_m: float = 1.2
    spacing: str = "linear"
    log_inner_fraction: float = 0.0625
    steepness: float = 20.0
    histogram_sampling: str = "resample"
    histogram_radial_samples: int = 4
    dynthresh: bool = True
    fixed_threshold: float = 0.5
    threshold_levels: int = 128
    threshold_grid: str = "log"
    threshold_log_min: float = 1e-4
    threshold_smooth_bins: float = 2.0
    threshold_min_prominence: float = 0.1

    def __post_init__(self) -> None:
        choices = {
            "kind": KINDS,
            "matte_source": MATTE_SOURCES,
            "background_model": BACKGROUND_MODELS,
            "fusion": FUSIONS,
            "outside": OUTSIDE_POLICIES,
            "spacing": SPACINGS,
            "histogram_sampling": SAMPLINGS,
            "threshold_grid": GRIDS,
        }
        for key, allowed in choices.items():
            if getattr(self, key) not in allowed:
                raise ValueError(f"representation.{key} must be one of {allowed}, got {getattr(self, key)!r}")
        if self.decode_reduction != "auto" and self.decode_reduction not in REDUCTIONS:
            raise ValueError(f"representation.decode_reduction must be 'auto' or one of {REDUCTIONS}, got {self.decode_reduction!r}")
        if not (self.key_black is None or self.key_black == "auto" or 0 <= float(self.key_black) < 1):
            raise ValueError(f"representation.matte.key.black must be 'auto', null or in [0, 1), got {self.key_black!r}")
        for key in ("voxel_size_m", "r_max_m", "steepness", "difference_scale", "min_pixels_per_voxel", "key_softness"):
            if not getattr(self, key) > 0:
                raise ValueError(f"representation.{key} must be positive, got {getattr(self, key)}")
        if not 0 <= self.fixed_threshold <= 1:
            raise ValueError(f"representation.fixed_threshold must lie in [0, 1], got {self.fixed_threshold}")
        if self.histogram_radial_samples < 1:
            raise ValueError(f"representation.histogram.radial_samples must be >= 1, got {self.histogram_radial_samples}")
        if self.bins < 2 or self.shells < 1 or self.cell < 1 or self.background_frames < 1:
            raise ValueError("representation: bins >= 2, shells >= 1, cell >= 1 and background_frames >= 1 are required")

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any]) -> RepresentationConfig:
        """From the ``representation`` config group (a dict or an OmegaConf node), nested as in the YAML."""
        try:
            from omegaconf import DictConfig, OmegaConf

            if isinstance(cfg, DictConfig):
                cfg = OmegaConf.to_container(cfg, resolve=True)
        except ImportError:  # pragma: no cover - omegaconf ships with hydra
            pass
        flat: dict[str, Any] = {}
        for key, value in dict(cfg).items():
            if isinstance(value, Mapping):
                for sub, sub_value in value.items():
                    if (key, sub) == ("matte", "key"):
                        flat.update(_key_fields(sub_value))
                        continue
                    flat[_NESTED.get((key, sub), f"{key}_{sub}")] = sub_value
            else:
                flat[key] = value
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(flat) - known)
        if unknown:
            raise ValueError(f"representation: unknown keys {unknown}")
        return cls(**flat)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _key_fields(key: Mapping[str, Any] | None) -> dict[str, Any]:
    """``matte.key`` (a mapping, or null for the literal eq. 1) -> the ``key_*`` fields."""
    if key is None:
        return {"key_black": None}
    return {f"key_{name}": value for name, value in dict(key).items()}


# Nested YAML keys -> dataclass fields where the flat name would read badly.
_NESTED = {
    ("matte", "source"): "matte_source",
    ("matte", "background_model"): "background_model",
    ("matte", "background_frames"): "background_frames",
    ("matte", "difference_scale"): "difference_scale",
    ("decode", "reduction"): "decode_reduction",
    ("decode", "min_pixels_per_voxel"): "min_pixels_per_voxel",
    ("hull", "fusion"): "fusion",
    ("hull", "outside"): "outside",
    ("hull", "coarse_to_fine"): "coarse_to_fine",
    ("hull", "cell"): "cell",
    ("hull", "min_occupancy"): "min_occupancy",
    ("histogram", "bins"): "bins",
    ("histogram", "shells"): "shells",
    ("histogram", "r_max_m"): "r_max_m",
    ("histogram", "spacing"): "spacing",
    ("histogram", "log_inner_fraction"): "log_inner_fraction",
    ("histogram", "steepness"): "steepness",
    ("dynthresh", "enabled"): "dynthresh",
    ("dynthresh", "fixed"): "fixed_threshold",
    ("dynthresh", "levels"): "threshold_levels",
    ("dynthresh", "grid"): "threshold_grid",
    ("dynthresh", "log_min"): "threshold_log_min",
    ("dynthresh", "smooth_bins"): "threshold_smooth_bins",
    ("dynthresh", "min_prominence"): "threshold_min_prominence",
}
