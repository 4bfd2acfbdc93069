"""``mvvbench estimate``: the estimator, its MLflow model, the MCAP/BVH output and the live loop.

What an estimator computes follows its declared kind, not its method's name: unknown kinds and
the oracle are refused, and a folder or registered model logged before estimators recorded their
kind is refused with a message naming it. The fast tests use a tiny fitted NN estimator (an
untrained CNN1's descriptors, nearest neighbour on two smoke Ballet sequences, the histogram
facing and pose root offset) on a third sequence. The slow test runs Table 2 cells as ``mvvbench run`` does and checks that estimating
the test sequence with the registered models gives the metrics the cells tracked.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from mvvbench.capture.reader import open_capture
from mvvbench.estimate.estimator import FORMAT_VERSION, Estimator, EstimatorFormatError, FacingModel, Placement
from mvvbench.estimate.mlflow_model import load_estimator, mlflow_store

SMOKE = ["profile=smoke", "representation.voxel_size_m=0.1"]
TRAIN, TEST = ("arabesque", "plie"), "turns"


def _front_end_arrays(estimator: Estimator, path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(histograms, centroids, rotations, bone offsets, joint positions) of every frame of a capture."""
    with open_capture(path) as capture:
        front = estimator.front_end(capture)
        volumes = [estimator.frame_volume(front, capture.encoded_images(i)) for i in range(capture.frame_count)]
        poses = capture.poses()
    return (
        np.stack([h for h, _ in volumes]),
        np.stack([c for _, c in volumes]),
        poses.local_rotations,
        poses.bone_offsets,
        poses.positions,
    )


def _floor(representation: dict, method: str = "MEAN") -> Estimator:
    """A floor estimator: the identity pose at the centroid (no network to fit)."""
    return Estimator(
        kind="floor",
        method=method,
        representation=representation,
        skeleton=np.zeros((21, 3)),
        mean_pose=np.tile([1.0, 0, 0, 0], (21, 1)),
        placement=Placement("centroid"),
    )


@pytest.fixture(scope="module")
def world(tmp_path_factory, compose_config) -> dict:
    """Smoke Ballet captures and a tiny NN estimator fitted on two of them."""
    from mvvbench.embeddings import make_embedding
    from mvvbench.embeddings.root_offset import PoseRootOffset
    from mvvbench.embeddings.yaw import facing_free, longitude_spectra, yaw_of
    from mvvbench.experiments.common import container
    from mvvbench.models.cnn1 import CNN1
    from mvvbench.models.descriptors import extract
    from mvvbench.models.train import network_kwargs
    from mvvbench.studio import synthesise

    root = tmp_path_factory.mktemp("estimate")
    synthesise(compose_config("synth", ["dataset=ballet", "profile=smoke", f"output={root / 'ballet'}"]), root / "ballet")
    cfg = compose_config("run", [*SMOKE, "table2_method=nn"])
    representation = container(cfg.representation)
    sections = {k: container(cfg[k]) for k in ("model", "augment", "train")}
    network = CNN1(
        int(cfg.model.num_classes), descriptor_layer=str(cfg.model.descriptor_layer), **network_kwargs(sections, in_channels=5)
    ).eval()
    probe = _floor(representation)
    parts = [_front_end_arrays(probe, root / "ballet" / f"{name}.mcap") for name in TRAIN]
    histograms, centroids, rotations, bones, positions = (np.concatenate(a) for a in zip(*parts, strict=True))
    descriptors = extract(network, histograms, "fc2", progress=False)
    embedding = make_embedding({"method": "nn", "nn": container(cfg.embedding.nn)}).fit(descriptors, facing_free(rotations))
    estimator = Estimator(
        kind="embedding",
        method="NN",
        representation=representation,
        skeleton=bones.mean(axis=0),
        network=network,
        descriptor_layer="fc2",
        embedding=embedding,
        facing=FacingModel(longitude_spectra(histograms, latitude_bands=8), yaw_of(rotations[:, 0]), 5, 8),
        placement=Placement("centroid_plus_pose_offset", pose_offset=PoseRootOffset().fit(rotations, bones, positions[:, 0], centroids)),
        info={"registered_name": "mvvbench-test-NN"},
    )
    test_path = root / "ballet" / f"{TEST}.mcap"
    with open_capture(test_path) as capture:
        reference = estimator.estimate_capture(capture)
    return {"root": root, "estimator": estimator, "test": test_path, "reference": reference}


def test_estimator_folder_round_trip_gives_the_same_estimates(world, tmp_path):
    folder = world["estimator"].save(tmp_path / "estimator")
    loaded = load_estimator(str(folder))
    with open_capture(world["test"]) as capture:
        again = loaded.estimate_capture(capture)
    np.testing.assert_array_equal(again.positions, world["reference"].positions)
    np.testing.assert_array_equal(again.rotations, world["reference"].rotations)
    assert np.isfinite(world["reference"].positions).all() and world["reference"].positions.shape == (12, 21, 3)


def test_behaviour_follows_the_kind_whatever_the_method_is_called():
    """A plug-in's floor named FOO is a floor; unknown kinds, the oracle and missing parts are refused."""
    floor = _floor({}, method="FOO")
    estimates = floor.estimate(np.zeros((3, 1, 2, 2), np.float32), np.array([[0.0, 0.0, 1.0]] * 3))
    assert floor.gives_rotations and estimates.variance is None
    np.testing.assert_array_equal(estimates.rotations, np.tile([1.0, 0, 0, 0], (3, 21, 1)))
    np.testing.assert_allclose(estimates.positions[:, 0], [[0.0, 0.0, 1.0]] * 3)
    parts = {"representation": {}, "skeleton": np.zeros((21, 3)), "mean_pose": np.tile([1.0, 0, 0, 0], (21, 1))}
    with pytest.raises(
        ValueError, match=r"estimator FOO: kind must be one of \('embedding', 'regression', 'floor', 'volumetric'\), got 'retrieval'"
    ):
        Estimator(kind="retrieval", method="FOO", placement=Placement("centroid"), **parts)
    with pytest.raises(ValueError, match=r"estimator ORACLE: kind 'oracle' is not an estimator"):
        Estimator(kind="oracle", method="ORACLE", placement=Placement("centroid"), **parts)
    with pytest.raises(ValueError, match=r"estimator FOO \(kind embedding\) needs \['network', 'embedding'\]"):
        Estimator(kind="embedding", method="FOO", placement=Placement("centroid"), **parts)
    with pytest.raises(ValueError, match=r"estimator REG\+FT \(kind regression\) needs \['network'\]"):
        Estimator(kind="regression", method="REG+FT", **parts)
    with pytest.raises(ValueError, match=r"estimator VOX \(kind volumetric\) needs \['network', 'mean_pose'\]"):
        Estimator(kind="volumetric", method="VOX", representation={}, skeleton=np.zeros((21, 3)))
    with pytest.raises(TypeError):  # kind and method are keywords: two strings are never swapped
        Estimator("floor", "MEAN", {}, np.zeros((21, 3)))  # type: ignore[misc]


def test_a_volumetric_estimator_reads_cubes_retargets_its_positions_and_round_trips(world, tmp_path, compose_config):
    """VOX (kind volumetric): the front end gives the occupancy cube, the rotations are retargeted from
    the positions onto the capture's bones, and its folder (weights by save_vox) gives back the same estimates."""
    import torch

    from mvvbench.experiments.common import container
    from mvvbench.models.vox import positions_to_rotations
    from mvvbench.models.vox_training import vox_model

    cfg = compose_config("run", [*SMOKE, "table2_method=vox"])
    torch.manual_seed(0)
    network = vox_model(container(cfg.vox), half_side_m=float(cfg.representation.histogram.r_max_m)).eval()
    mean_pose = np.tile([1.0, 0.0, 0.0, 0.0], (21, 1))
    estimator = Estimator(
        kind="volumetric",
        method="VOX",
        representation=container(cfg.representation),
        skeleton=world["estimator"].skeleton,
        network=network,
        mean_pose=mean_pose,
    )
    with open_capture(world["test"]) as capture:
        side = int(cfg.representation.cube.side)
        assert estimator.front_end(capture).histogram_shape() == (1, side, side, side)
        first = estimator.estimate_capture(capture, frames=np.arange(3))
        bones = np.asarray(capture.poses().bone_offsets)[:3]
    assert first.positions.shape == (3, 21, 3) and np.isfinite(first.positions).all() and first.variance is None
    np.testing.assert_allclose(first.rotations, positions_to_rotations(first.positions, bones, reference_wxyz=mean_pose))
    loaded = load_estimator(str(estimator.save(tmp_path / "vox")))
    with open_capture(world["test"]) as capture:
        again = loaded.estimate_capture(capture, frames=np.arange(3))
    np.testing.assert_array_equal(again.positions, first.positions)
    np.testing.assert_array_equal(again.rotations, first.rotations)
    with pytest.raises(ValueError, match=r"expected \(F, 1, S, S, S\) cubes"):
        estimator.estimate(np.zeros((2, 5, 8, 8), np.float32), np.zeros((2, 3)))


def test_a_folder_logged_without_a_kind_is_refused_naming_the_folder(tmp_path):
    folder = _floor({}, method="GP+X").save(tmp_path / "old-estimator")
    settings = json.loads((folder / "estimator.json").read_text())
    assert settings["format"] == FORMAT_VERSION and settings["kind"] == "floor" and settings["method"] == "GP+X"
    loaded = Estimator.load(folder)
    assert (loaded.kind, loaded.method) == ("floor", "GP+X")
    del settings["kind"]
    settings["format"] = 1
    (folder / "estimator.json").write_text(json.dumps(settings))
    for load in (Estimator.load, load_estimator):
        with pytest.raises(EstimatorFormatError, match=rf"{folder}: an estimator without a kind .*older mvvbench.*re-log it"):
            load(str(folder))


def test_a_registered_model_of_an_older_mvvbench_is_refused_naming_its_uri(tmp_path, monkeypatch):
    """Format 1 through the registry: an estimator.json without a kind, or the model file of
    before the split (``mvvbench.estimate.model``), gives the re-log message, not an ImportError."""
    import mlflow

    from mvvbench.estimate.mlflow_model import log_estimator

    monkeypatch.chdir(tmp_path)  # the store's default artifact root is ./mlruns
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    client = mlflow.MlflowClient(uri)
    run = client.create_run(client.create_experiment("old-models"))
    folders = {}
    for name in ("old-kind", "old-code"):
        info, _ = log_estimator(_floor({}, method="MEAN"), tracking_uri=uri, run_id=run.info.run_id, registered_model_name=name)
        (folders[name],) = (tmp_path / "mlruns").rglob(info.model_id)
    client.set_terminated(run.info.run_id)
    settings_path = next(folders["old-kind"].rglob("estimator.json"))
    settings = json.loads(settings_path.read_text())
    del settings["kind"]
    settings_path.write_text(json.dumps({**settings, "format": 1}))
    code = next(folders["old-code"].rglob("pyfunc_model.py"))
    code.write_text(code.read_text().replace("mvvbench.estimate.mlflow_model", "mvvbench.estimate.model"))
    with pytest.raises(EstimatorFormatError, match=r"^models:/old-kind/1: .*an estimator without a kind .*re-log it"):
        load_estimator("models:/old-kind/1", tracking_uri=uri)
    with pytest.raises(EstimatorFormatError, match=r"^models:/old-code/1: logged by an older mvvbench .*re-log it"):
        load_estimator("models:/old-code/1", tracking_uri=uri)


def test_one_frame_of_views_gives_that_frame_of_the_capture_estimate(world):
    """The live path (a batch of one, the capture's skeleton) agrees with the batch over the capture."""
    estimator = world["estimator"]
    with open_capture(world["test"]) as capture:
        front = estimator.front_end(capture)
        histogram, centroid = estimator.frame_volume(front, capture.encoded_images(5))
        bones = capture.poses().bone_offsets[5]
    single = estimator.estimate(histogram[None], centroid[None], bones[None])
    np.testing.assert_allclose(single.positions[0], world["reference"].positions[5], atol=1e-6)


def test_logged_model_loads_from_models_runs_and_local_uris_and_predicts_the_estimates(world, tmp_path, monkeypatch):
    import mlflow
    import pandas as pd

    from mvvbench.estimate.mlflow_model import log_estimator

    monkeypatch.chdir(tmp_path)  # the store's default artifact root is ./mlruns
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    client = mlflow.MlflowClient(uri)
    run = client.create_run(client.create_experiment("estimate-test"))
    fluent = (mlflow.get_tracking_uri(), mlflow.get_registry_uri(), {k: v for k, v in os.environ.items() if k.startswith("MLFLOW_")})
    started = time.perf_counter()
    info, version = log_estimator(world["estimator"], tracking_uri=uri, run_id=run.info.run_id, registered_model_name="mvvbench-test-NN")
    assert time.perf_counter() - started < 20  # no environment inference (it takes minutes)
    client.set_terminated(run.info.run_id)
    assert version == "1" and info.signature.inputs.input_names() == ["capture", "frame", "views"]
    # Logging and loading leave MLflow's fluent state and environment as they found them (a later
    # cell of the same process composes ${oc.env:MLFLOW_TRACKING_URI}).
    assert (
        mlflow.get_tracking_uri(),
        mlflow.get_registry_uri(),
        {k: v for k, v in os.environ.items() if k.startswith("MLFLOW_")},
    ) == fluent
    (tmp_path / "dl").mkdir()
    with mlflow_store(uri):  # runs:/ finds the logged model through the fluent store, whatever tracking_uri says
        local = mlflow.artifacts.download_artifacts(f"runs:/{run.info.run_id}/estimator", dst_path=str(tmp_path / "dl"))
    for model_uri in ("models:/mvvbench-test-NN/1", f"runs:/{run.info.run_id}/estimator", local):
        with open_capture(world["test"]) as capture:
            estimates = load_estimator(model_uri, tracking_uri=uri).estimate_capture(capture)
        np.testing.assert_array_equal(estimates.positions, world["reference"].positions)
    with mlflow_store(uri):
        model = mlflow.pyfunc.load_model("models:/mvvbench-test-NN/1")
    table = model.predict(pd.DataFrame({"capture": [str(world["test"])]}))
    assert list(table["frame_index"]) == list(range(12))
    np.testing.assert_array_equal(np.stack(table["positions_m"]).reshape(12, 21, 3), world["reference"].positions)
    with open_capture(world["test"]) as capture:
        views = capture.encoded_images(3)
    one = model.predict(pd.DataFrame({"capture": [str(world["test"])], "frame": [3], "views": [views]}))
    np.testing.assert_allclose(np.reshape(one["positions_m"][0], (21, 3)), world["reference"].positions[3], atol=1e-6)


def test_estimate_writes_both_topics_in_their_schemas_a_bvh_and_the_table_metrics(world, tmp_path):
    from mcap.reader import make_reader

    from mvvbench.capture.schemas import MESSAGE_CLASSES
    from mvvbench.estimate import cli
    from mvvbench.estimate.writer import BONE_COLOUR
    from mvvbench.evaluation import pose_error_summary
    from mvvbench.skeleton.bvh_reader import load_bvh
    from mvvbench.skeleton.kinematics import forward_kinematics

    folder = world["estimator"].save(tmp_path / "estimator")
    output, bvh = tmp_path / "estimates.mcap", tmp_path / "estimates.bvh"
    overrides, _ = cli.overrides_of([str(world["test"]), f"model={folder}", f"output={output}", f"bvh={bvh}", "--images", "progress=false"])
    result = cli.run(cli.compose(overrides))
    reference = world["reference"]
    with open_capture(world["test"]) as capture:
        poses = capture.poses()
    expected = pose_error_summary(poses.positions, reference.positions, poses.local_rotations, reference.rotations)
    assert result["frames"] == 12
    for name, value in expected.items():
        tracked = [v for k, v in result["metrics"].items() if k.split("/")[-1] == name]
        assert tracked == [pytest.approx(value, rel=1e-9)], name
    with open(output, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert schemas["/estimate/skeleton"] == "mvvbench.SkeletonPose"
        assert schemas["/estimate/skeleton_scene"] == "foxglove.SceneUpdate"
        assert schemas["/cam0/image"] == "foxglove.CompressedImage" and "/mocap/skeleton_scene" in schemas
        decoded = {topic: [] for topic in ("/estimate/skeleton", "/estimate/skeleton_scene", "/mocap/skeleton_scene")}
        for _, channel, message in reader.iter_messages(topics=list(decoded)):
            decoded[channel.topic].append(MESSAGE_CLASSES[schemas[channel.topic]].FromString(message.data))
    joints = np.array([[[j.position.x, j.position.y, j.position.z] for j in m.joints] for m in decoded["/estimate/skeleton"]])
    np.testing.assert_allclose(joints, reference.positions, atol=1e-12)
    estimate_colour = decoded["/estimate/skeleton_scene"][0].entities[0].lines[0].color
    truth_colour = decoded["/mocap/skeleton_scene"][0].entities[0].lines[0].color
    assert (estimate_colour.r, estimate_colour.g, estimate_colour.b) == pytest.approx((BONE_COLOUR.r, BONE_COLOUR.g, BONE_COLOUR.b))
    assert (estimate_colour.r, estimate_colour.g, estimate_colour.b) != pytest.approx((truth_colour.r, truth_colour.g, truth_colour.b))
    clip = load_bvh(bvh)
    replayed, _ = forward_kinematics(clip.skeleton, clip.local_rotations, clip.root_positions)
    np.testing.assert_allclose(replayed, reference.positions, atol=1e-4)


def test_follow_estimates_frames_as_a_background_writer_appends_them(world, tmp_path):
    from mvvbench.capture.writer import CaptureWriter
    from mvvbench.estimate.follow import follow, latency_summary

    live = tmp_path / "live.mcap"
    finished_at: list[float] = []

    def write() -> None:
        with (
            open_capture(world["test"]) as source,
            CaptureWriter(live, metadata=source.metadata, cameras=source.cameras, skeleton=source.skeleton, chunk_size=1 << 12) as writer,
        ):
            for frame in source:
                writer.write_frame(frame.timestamp_ns, frame.encoded_images, pose=frame.pose, label=frame.label)
                time.sleep(0.15)
        finished_at.append(time.perf_counter())

    results = []
    thread = threading.Thread(target=write)
    thread.start()
    reader = follow(
        live, world["estimator"], lambda result, _: results.append((time.perf_counter(), result)), poll_s=0.02, idle_timeout_s=20
    )
    thread.join()
    assert reader.finished and len(results) == 12
    assert results[0][0] < finished_at[0]  # estimated while the capture was still being written
    positions = np.concatenate([r.estimates.positions for _, r in results])
    np.testing.assert_allclose(positions, world["reference"].positions, atol=1e-6)
    assert len(reader.poses) == 12
    latency = latency_summary([r for _, r in results])
    assert {"mattes", "volume", "descriptor", "embedding", "total"} <= set(latency)
    assert all(v["median_ms"] > 0 for k, v in latency.items() if k != "placement")


@pytest.mark.slow
def test_estimating_the_test_sequence_gives_the_metrics_table2_tracked(tmp_path, monkeypatch, compose_config):
    """Table 2 cells at the smoke profile, tracked in a sqlite store, log and register their
    estimators; ``mvvbench estimate`` on the test sequence with the registered model prints
    (and returns) the metrics the cell tracked. NN covers CNN1 + embedding + facing; REG CNN2; VOX the
    occupancy cube, its network and the retargeting."""
    from mvvbench.base import tracking_store
    from mvvbench.estimate import cli
    from mvvbench.experiments.main_job import synthesise_datasets
    from mvvbench.experiments.runner import SweepContext, run_cell

    monkeypatch.chdir(tmp_path)  # the store's default artifact root is ./mlruns
    overrides = [
        *SMOKE,
        "experiment.feature_workers=1",
        f"data_dir={tmp_path}/data",
        f"cache_dir={tmp_path}/cache",
        f"tracking_uri=sqlite:///{tmp_path}/mlflow.db",
        "experiment=table2",
    ]
    synthesise_datasets(compose_config("run", overrides), "smoke")
    for method in ("NN", "REG", "VOX"):
        result = run_cell(
            compose_config("run", [*overrides, f"table2_method={method.lower()}"]), sweep=SweepContext(f"test-{method}", single=True)
        )
        client = tracking_store.client_for(f"sqlite:///{tmp_path}/mlflow.db")
        (version,) = client.search_model_versions(f"name = 'mvvbench-table2-{method}-fc64-dyn'")
        assert version.run_id == result.run_id
        capture = client.get_run(result.run_id).data.tags[tracking_store.TAG_CAPTURE]
        words = [
            capture,
            f"model=models:/mvvbench-table2-{method}-fc64-dyn/{version.version}",
            "progress=false",
            f"tracking_uri=sqlite:///{tmp_path}/mlflow.db",
        ]
        estimated = cli.run(cli.compose(cli.overrides_of(words)[0]))
        tracked = client.get_run(result.run_id).data.metrics
        assert estimated["metrics"] and set(estimated["metrics"]) <= set(tracked), method
        for name, value in estimated["metrics"].items():
            assert value == pytest.approx(tracked[name], rel=1e-6, abs=1e-9), (method, name)
