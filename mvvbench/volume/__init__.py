"""Volume stage: soft mattes -> probabilistic visual hull -> spherical histogram (sec. 3.1).

Scriptable API (world frame, metres, docs/conventions.md)::

    from mvvbench.volume import FrontEnd, RepresentationConfig
    front = FrontEnd(capture.cameras, capture.metadata.volume_min, capture.metadata.volume_max,
                     RepresentationConfig.from_mapping(cfg.representation))  # the composed conf/representation/ group
    frame = front.process_encoded(capture.encoded_images(0))
    frame.histogram  # (5, 64, 64) float32; frame.centroid (3,) m; frame.threshold.value D

or piece by piece: :class:`VoxelGrid`, :meth:`ProjectionMap.build`, :func:`blue_dominance` /
:func:`difference_matte`, :func:`probabilistic_visual_hull`, :func:`weighted_centroid`,
:func:`dynamic_threshold`, :func:`spherical_histogram`, :func:`dft_histogram`. Whole captures:
:func:`mvvbench.volume.features.extract_features`; pictures: :mod:`mvvbench.volume.pictures`.
"""

from mvvbench.volume.config import RepresentationConfig
from mvvbench.volume.grid import VoxelGrid
from mvvbench.volume.histogram import dft_histogram, shell_edges, spherical_histogram
from mvvbench.volume.hull import Hull, probabilistic_visual_hull, weighted_centroid
from mvvbench.volume.mattes import blue_dominance, decode_image, difference_matte, fit_background
from mvvbench.volume.pipeline import FrameVolume, FrontEnd
from mvvbench.volume.projection import BoundPyramid, MatteStack, ProjectionMap, choose_reduction
from mvvbench.volume.threshold import ThresholdResult, dynamic_threshold

__all__ = [
    "BoundPyramid",
    "FrameVolume",
    "FrontEnd",
    "Hull",
    "MatteStack",
    "ProjectionMap",
    "RepresentationConfig",
    "ThresholdResult",
    "VoxelGrid",
    "blue_dominance",
    "choose_reduction",
    "decode_image",
    "dft_histogram",
    "difference_matte",
    "dynamic_threshold",
    "fit_background",
    "probabilistic_visual_hull",
    "shell_edges",
    "spherical_histogram",
    "weighted_centroid",
]
