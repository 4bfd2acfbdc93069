"""``mvvbench estimate`` speed: end-to-end frames/s per Table 2 method against the front end alone.

Data: a synthetic Ballet capture set at the quick profile's sizes (9 cameras at 640 x 480, the
8 x 4 x 2 m volume at 5 cm, 64 x 64 histograms, CNN1-small / CNN2-small with FC 1024) or, with
``--quick``, at the smoke profile's (160 x 120, 10 cm voxels, 32 x 32). Estimators for NN, PLE,
GP, REG, MEAN and VOX are fitted on the training sequences' front-end output (the networks keep
their initial weights: speed does not depend on them; the embeddings are fitted with the profile's
options on their descriptors), then run on the test sequence. VOX's front end builds the occupancy
cube (``conf/representation/cube.yaml``) where the others build the histogram; its ratio is to the
histogram front end alone, like the others', and its own front end alone is printed beside it.

Measured in one process, on the same frames, median of ``--repeats``:

1. the front end alone (JPEG decode at the configured reduction, mattes, PVH, histogram), one
   frame at a time, as ``estimate --follow`` runs it;
2. per method, the whole estimate one frame at a time (front end + descriptor + embedding +
   facing + placement: the live path), and its ratio to (1);
3. per method, the back end over the whole test sequence in one batch (``estimate CAPTURE``).

Target: >= 25 frames/s end to end on 2 cores for NN, PLE, GP, REG and VOX (the paper's real-time
claim). Run: ``.venv/bin/python benchmarks/bench_estimate.py [--quick]`` (``--quick``: < 2 min).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mvvbench.capture.reader import open_capture  # noqa: E402
from mvvbench.estimate.estimator import Estimator, FacingModel, Placement, StageTimes  # noqa: E402

TRAIN, TEST = ("arabesque", "plie", "port_de_bras", "releve"), "turns"
METHODS = ("NN", "PLE", "GP", "REG", "MEAN", "VOX")
TARGET_FPS = 25.0


def compose(profile: str):
    """(the run config, VOX's run config (``table2_method=vox``: the cube representation), the synth config)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from mvvbench.base.paths import CONF_DIR

    overrides = [f"profile={profile}"] + (["representation.voxel_size_m=0.1"] if profile == "smoke" else [])
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return (
            hydra_compose("run", overrides=overrides),
            hydra_compose("run", overrides=[*overrides, "table2_method=vox"]),
            hydra_compose("synth", ["dataset=ballet", f"profile={profile}"]),
        )


def vox_estimator(vox_cfg, skeleton: np.ndarray, mean_rotations: np.ndarray) -> Estimator:
    """VOX at the profile's size (untrained weights), retargeting with ``mean_rotations`` (21, 4) wxyz."""
    from mvvbench.experiments.common import container
    from mvvbench.models.vox_training import vox_model

    network = vox_model(container(vox_cfg.vox), half_side_m=float(vox_cfg.representation.histogram.r_max_m)).eval()
    representation = container(vox_cfg.representation)
    return Estimator(
        kind="volumetric", method="VOX", representation=representation, skeleton=skeleton, network=network, mean_pose=mean_rotations
    )


def embedding_options(cfg, name: str) -> dict:
    """conf/embedding/<name>.yaml at the profile of ``cfg``: what ``table2_method=<name>`` composes."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from mvvbench.base.paths import CONF_DIR
    from mvvbench.experiments.common import container

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        composed = hydra_compose("run", overrides=[f"profile={cfg.profile_name}", f"table2_method={name}"])
    return container(composed.embedding[name])


def front_end_arrays(estimator: Estimator, path: Path) -> dict[str, np.ndarray]:
    with open_capture(path) as capture:
        front = estimator.front_end(capture)
        volumes = [estimator.frame_volume(front, capture.encoded_images(i)) for i in range(capture.frame_count)]
        poses = capture.poses()
    return {
        "histograms": np.stack([h for h, _ in volumes]),
        "centroids": np.stack([c for _, c in volumes]),
        "rotations": poses.local_rotations,
        "bones": poses.bone_offsets,
        "positions": poses.positions,
    }


def fit_estimators(cfg, representation: dict, train: dict[str, np.ndarray]) -> dict[str, Estimator]:
    """One estimator per method, fitted on ``train`` as Table 2 fits them (facing by histogram shift,
    root by the pose-regressed offset); the networks are untrained."""
    from mvvbench.embeddings import make_embedding
    from mvvbench.embeddings.floors import mean_pose
    from mvvbench.embeddings.root_offset import PoseRootOffset
    from mvvbench.embeddings.yaw import facing_free, longitude_spectra, yaw_of
    from mvvbench.experiments.common import container
    from mvvbench.models.cnn1 import CNN1
    from mvvbench.models.cnn2 import CNN2
    from mvvbench.models.descriptors import extract
    from mvvbench.models.train import network_kwargs

    sections = {k: container(cfg[k]) for k in ("model", "augment", "train")}
    cnn1 = CNN1(
        int(cfg.model.num_classes), descriptor_layer=str(cfg.model.descriptor_layer), **network_kwargs(sections, in_channels=5)
    ).eval()
    cnn2 = CNN2(**network_kwargs({**sections, "model": container(cfg.regression_model)}, in_channels=5)).eval()
    rotations = train["rotations"]
    skeleton = train["bones"].mean(axis=0)
    bands = int(cfg.table2.yaw_latitude_bands)
    facing = FacingModel(
        longitude_spectra(train["histograms"], latitude_bands=bands),
        yaw_of(rotations[:, 0]),
        min(int(cfg.table2.yaw_neighbours), len(rotations)),
        bands,
    )
    placement = Placement(
        "centroid_plus_pose_offset",
        pose_offset=PoseRootOffset().fit(rotations, train["bones"], train["positions"][:, 0], train["centroids"]),
    )
    descriptors = extract(cnn1, train["histograms"], str(cfg.model.descriptor_layer), progress=False)
    estimators = {
        "REG": Estimator(kind="regression", method="REG", representation=representation, skeleton=skeleton, network=cnn2),
        "MEAN": Estimator(
            kind="floor",
            method="MEAN",
            representation=representation,
            skeleton=skeleton,
            mean_pose=mean_pose(facing_free(rotations)),
            facing=facing,
            placement=placement,
        ),
    }
    for method in ("NN", "PLE", "GP"):
        name = method.lower()
        embedding = make_embedding({"method": name, name: embedding_options(cfg, name)}).fit(descriptors, facing_free(rotations))
        estimators[method] = Estimator(
            kind="embedding",
            method=method,
            representation=representation,
            skeleton=skeleton,
            network=cnn1,
            descriptor_layer=str(cfg.model.descriptor_layer),
            embedding=embedding,
            facing=facing,
            placement=placement,
        )
    return estimators


def median_fps(frames: int, run, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return frames / statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smoke-profile sizes (< 2 minutes)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--data",
        type=Path,
        help="a folder for the profile's Ballet captures: synthesised there when"
        " it has none, reused when it has (default: a temporary folder)",
    )
    args = parser.parse_args()
    import torch

    from mvvbench.experiments.common import container
    from mvvbench.studio import synthesise

    profile = "smoke" if args.quick else "quick"
    cfg, vox_cfg, synth_cfg = compose(profile)
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data or Path(tmp) / "ballet"
        if not (data / f"{TEST}.mcap").is_file():
            started = time.perf_counter()
            synthesise(synth_cfg, data)
            print(f"synthesised Ballet ({profile} profile) in {time.perf_counter() - started:.0f} s")
        representation = container(cfg.representation)
        probe = Estimator(
            kind="floor",
            method="MEAN",
            representation=representation,
            skeleton=np.zeros((21, 3)),
            mean_pose=np.tile([1.0, 0, 0, 0], (21, 1)),
            placement=Placement("centroid"),
        )
        parts = [front_end_arrays(probe, data / f"{name}.mcap") for name in TRAIN]
        train = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        estimators = fit_estimators(cfg, representation, train)
        from mvvbench.embeddings.floors import mean_pose

        estimators["VOX"] = vox_estimator(vox_cfg, train["bones"].mean(axis=0), mean_pose(train["rotations"]))
        with open_capture(data / f"{TEST}.mcap") as capture:
            encoded = [capture.encoded_images(i) for i in range(capture.frame_count)]
            bones = capture.poses().bone_offsets
            front = probe.front_end(capture)
            cube_front = estimators["VOX"].front_end(capture)
        frames = len(encoded)
        print(
            f"{profile} sizes: {len(front.cameras)} cameras {front.cameras[0].width}x{front.cameras[0].height}"
            f" decoded at 1/{front.reduction}, histograms {front.histogram_shape()}, FC {cfg.model.fc},"
            f" {len(train['rotations'])} training frames, {frames} test frames, torch threads {torch.get_num_threads()}"
        )

        def front_only() -> None:
            for views in encoded:
                probe.frame_volume(front, views)

        def cube_front_only() -> None:
            for views in encoded:
                probe.frame_volume(cube_front, views)

        base = median_fps(frames, front_only, args.repeats)
        volumes = [probe.frame_volume(front, views) for views in encoded]
        cubes = [probe.frame_volume(cube_front, views) for views in encoded]
        test_inputs = {
            "histogram": (np.stack([h for h, _ in volumes]), np.stack([c for _, c in volumes])),
            "cube": (np.stack([h for h, _ in cubes]), np.stack([c for _, c in cubes])),
        }
        print(f"front end alone, one frame at a time: {base:7.1f} frames/s")
        print(
            f"VOX's front end alone (occupancy cube {cube_front.histogram_shape()}): "
            f"{median_fps(frames, cube_front_only, args.repeats):7.1f} frames/s"
        )
        print(f"{'method':<6} {'live fps':>9} {'ratio':>6} {'target':>7} {'batch back end fps':>19}  ms per frame (live)")
        for method in METHODS:
            estimator = estimators[method]
            volumetric = estimator.kind == "volumetric"
            method_front, (test_volumes, test_centroids) = (
                (cube_front, test_inputs["cube"]) if volumetric else (front, test_inputs["histogram"])
            )
            times = StageTimes()

            def live() -> None:
                for i, views in enumerate(encoded):
                    volume, centroid = estimator.frame_volume(method_front, views, times)
                    estimator.estimate(volume[None], centroid[None], bones[i][None], times)

            def batch_back_end() -> None:
                estimator.estimate(test_volumes, test_centroids, bones)

            fps = median_fps(frames, live, args.repeats)
            batch = median_fps(frames, batch_back_end, args.repeats)
            per_stage = ", ".join(f"{s} {1e3 * t / (frames * args.repeats):.1f}" for s, t in times.seconds.items() if t > 0)
            verdict = "ok" if fps >= TARGET_FPS or method == "MEAN" else "MISS"
            print(f"{method:<6} {fps:9.1f} {fps / base:6.2f} {verdict:>7} {batch:19.1f}  {per_stage}")


if __name__ == "__main__":
    main()
