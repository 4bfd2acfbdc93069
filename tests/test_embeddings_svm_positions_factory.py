"""SVM scores for MAP, joint positions by forward kinematics, and building embeddings from config."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from omegaconf import OmegaConf
from scipy.spatial.transform import Rotation

from mvvbench.base.paths import CONF_DIR as CONF
from mvvbench.embeddings import (
    NearestNeighbourEmbedding,
    PiecewiseLinearEmbedding,
    SVMClassifier,
    joint_positions_from_rotations,
    make_classifier,
    make_embedding,
    mean_root_offset,
)
from mvvbench.embeddings.gp_regression import GaussianProcessEmbedding
from mvvbench.embeddings.gplvm import GPLVMEmbedding
from mvvbench.evaluation import accuracy, mean_average_precision
from mvvbench.skeleton.joints import Skeleton
from mvvbench.skeleton.kinematics import forward_kinematics


def _blobs(per_class: int, classes: int, shape: tuple[int, ...], seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = np.random.default_rng(99).normal(scale=3.0, size=(classes, int(np.prod(shape))))
    y = np.repeat(np.arange(classes), per_class)
    X = centres[y] + rng.normal(size=(len(y), centres.shape[1]))
    return X.reshape(len(y), *shape).astype(np.float32), y


def test_svm_separates_classes_of_flattened_dft_histograms_and_scores_every_class():
    X, y = _blobs(15, 4, (5, 6, 4), seed=0)
    X_test, y_test = _blobs(10, 4, (5, 6, 4), seed=1)
    svm = SVMClassifier(num_classes=6).fit(X, y)
    scores = svm.decision_function(X_test)
    assert scores.shape == (40, 6)
    assert accuracy(y_test, svm.predict(X_test)) == 1.0
    assert mean_average_precision(y_test, scores) == pytest.approx(1.0)
    # Classes 4 and 5 never occurred in training: they score below every trained class.
    assert (scores[:, 4:].max(axis=1) < scores[:, :4].min(axis=1)).all()


def test_svm_rejects_labels_outside_its_classes():
    X, y = _blobs(5, 3, (8,), seed=2)
    with pytest.raises(ValueError, match=r"\[0, 2\)"):
        SVMClassifier(num_classes=2).fit(X, y)


def test_identity_rotations_give_the_rest_pose_rooted_at_the_centroid_plus_offset():
    skeleton = Skeleton.standard(1.8)
    identity = np.tile([1.0, 0.0, 0.0, 0.0], (3, 21, 1))
    centroids = np.array([[0.0, 0.0, 1.0], [1.0, 2.0, 1.0], [-1.0, 0.5, 0.9]])
    lowered = np.array([0.0, 0.0, -0.1])
    positions = joint_positions_from_rotations(identity, skeleton.offsets, centroids, root_offset=lowered)
    np.testing.assert_allclose(positions[:, 0], centroids + lowered)
    rest, _ = forward_kinematics(skeleton, identity[:1], np.zeros((1, 3)))
    np.testing.assert_allclose(positions - positions[:, :1], np.broadcast_to(rest - rest[:, :1], positions.shape))


def test_positions_follow_per_frame_skeletons_and_rotations():
    rng = np.random.default_rng(3)
    rotations = Rotation.random(2 * 21, random_state=4).as_quat(scalar_first=True).reshape(2, 21, 4)
    offsets = np.stack([Skeleton.standard(1.6).offsets, Skeleton.standard(1.9).offsets])
    centroids = rng.normal(size=(2, 3))
    positions = joint_positions_from_rotations(rotations, offsets, centroids)
    for frame in range(2):
        one = slice(frame, frame + 1)
        expected, _ = forward_kinematics(Skeleton(offsets[frame]), rotations[one], centroids[one])
        np.testing.assert_allclose(positions[frame], expected[0])
    assert mean_root_offset(positions, centroids) == pytest.approx(np.zeros(3))


def test_every_embedding_config_builds_its_embedding():
    expected = {"nn": NearestNeighbourEmbedding, "ple": PiecewiseLinearEmbedding, "gp": GaussianProcessEmbedding, "gplvm": GPLVMEmbedding}
    for name, cls in expected.items():
        cfg = OmegaConf.load(CONF / "embedding" / f"{name}.yaml")
        assert isinstance(make_embedding(cfg), cls)
    svm = make_classifier(OmegaConf.load(CONF / "classifier" / "svm.yaml"), num_classes=20)
    assert isinstance(svm, SVMClassifier) and svm.num_classes == 20


def test_profiles_resize_only_options_the_embeddings_take(compose_config):
    for profile in ("smoke", "quick", "study", "paper"):
        for method in ("nn", "ple", "gp", "gplvm"):
            embedding = compose_config("run", [f"profile={profile}", f"table2_method={method}"]).embedding
            make_embedding({"method": method, method: OmegaConf.to_container(embedding[method])})  # an unknown option raises TypeError


def test_unknown_embedding_method_is_named():
    with pytest.raises(ValueError, match="'svr'"):
        make_embedding({"method": "svr"})


@pytest.mark.parametrize(
    ("target", "says"),
    [
        (None, "dotted class path"),
        ("mvvbench.embeddings.nope.Missing", "names nothing importable"),
        ("os.system", "not a scikit-learn estimator"),
    ],
)
def test_an_embedding_target_must_name_an_estimator_class(target, says):
    with pytest.raises(ValueError, match=f"embedding.nn: .*{says}"):
        make_embedding({"method": "nn", "nn": {"_target_": target}} if target else {"method": "nn", "nn": {}})


def test_every_target_in_the_packaged_config_resolves():
    from hydra.utils import get_object

    def targets(node):
        if isinstance(node, dict):
            for key, value in node.items():
                if key == "_target_" and value is not None:  # run.yaml leaves the cell builder to the experiment
                    yield value
                else:
                    yield from targets(value)
        elif isinstance(node, list):
            for item in node:
                yield from targets(item)

    found = [target for path in sorted(CONF.rglob("*.yaml")) for target in targets(yaml.safe_load(path.read_text()))]
    assert len(found) >= 8
    for target in found:
        get_object(target)
