"""SVM scores for MAP, joint positions by forward kinematics, and building embeddings from config."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from omegaconf import OmegaConf
from scipy.spatial.transform import Rotation
from sklearn.datasets import make_classification
from sklearn.svm import SVC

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


def _overlapping_classes(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """600 rows of 20 overlapping classes (scikit-learn's make_classification), 30 per class."""
    X, y = make_classification(
        n_samples=600,
        n_features=30,
        n_informative=10,
        n_redundant=0,
        n_classes=20,
        n_clusters_per_class=1,
        class_sep=0.7,
        random_state=seed,
    )
    return X.astype(np.float32), y


def test_one_vs_rest_scores_rank_each_classes_frames_without_ties():
    X, y = _overlapping_classes(seed=1000)
    svm = SVMClassifier(num_classes=20).fit(X[:450], y[:450])
    scores = svm.decision_function(X[450:])
    distinct = [len(np.unique(scores[:, c])) / len(scores) for c in range(20)]
    assert min(distinct) >= 0.99
    assert mean_average_precision(y[450:], scores) > 2 / 20, "well above chance (1/20)"
    # Column c is the margin of class c against the rest: libsvm's own RBF SVC on the scaled inputs gives it.
    scaled = ((X[450:] - svm.mean_) / svm.scale_).astype(np.float64)
    for c in (0, 19):
        binary = SVC(C=svm.C_, gamma=svm.gamma_).fit(svm.train_scaled_.astype(np.float64), y[:450] == c)
        np.testing.assert_allclose(scores[:, c], binary.decision_function(scaled), atol=1e-9)


def test_a_rows_scores_do_not_depend_on_the_batch_it_arrives_in():
    rng = np.random.default_rng(7)
    y = np.arange(120) % 4
    # DFT-histogram-like inputs: 1700 skewed non-negative bins, class-dependent in size
    X = (rng.gamma(0.3, size=(120, 5, 20, 17)) * (1 + y[:, None, None, None])).astype(np.float32)
    queries = rng.gamma(0.3, size=(40, 5, 20, 17)).astype(np.float32)
    svm = SVMClassifier(num_classes=4).fit(X, y)
    batch = svm.decision_function(queries)
    one_by_one = np.concatenate([svm.decision_function(queries[i : i + 1]) for i in range(len(queries))])
    np.testing.assert_allclose(one_by_one, batch, rtol=0, atol=1e-10)
    np.testing.assert_allclose(svm.decision_function(queries[::-3]), batch[::-3], rtol=0, atol=1e-10)


def test_grouped_inner_cv_picks_the_best_grid_point_and_refits_on_all_training_rows():
    X, y = _overlapping_classes(seed=1001)
    groups = np.array([f"performer{i % 5}" for i in range(len(y))])
    grid = {"C_grid": [0.1, 10.0], "gamma_scale_grid": [0.1, 1.0, 10.0], "inner_folds": 3}
    svm = SVMClassifier(num_classes=20, **grid).fit(X, y, groups=groups)
    assert svm.inner_cv_map_.shape == (2, 3) and ((0 < svm.inner_cv_map_) & (svm.inner_cv_map_ <= 1)).all()
    best_C, best_factor = np.unravel_index(np.argmax(svm.inner_cv_map_), (2, 3))
    heuristic = SVMClassifier(num_classes=20).fit(X, y).gamma_
    assert svm.C_ == grid["C_grid"][best_C] and svm.gamma_ == pytest.approx(heuristic * grid["gamma_scale_grid"][best_factor])
    refit = SVMClassifier(num_classes=20, C=svm.C_, gamma=svm.gamma_).fit(X, y)
    np.testing.assert_allclose(svm.decision_function(X[:50]), refit.decision_function(X[:50]), atol=1e-9)


def test_without_groups_or_with_a_single_point_grid_the_configured_c_and_gamma_are_used():
    X, y = _blobs(10, 3, (6,), seed=3)
    groups = np.repeat(["a", "b"], 15)
    without = SVMClassifier(num_classes=3, C=3.0, gamma=0.2, C_grid=[1, 10], gamma_scale_grid=[1, 2]).fit(X, y)
    single = SVMClassifier(num_classes=3, C=3.0, gamma=0.2).fit(X, y, groups=groups)
    for svm in (without, single):
        assert (svm.C_, svm.gamma_, svm.inner_cv_map_) == (3.0, 0.2, None)


def test_scalings_divide_centred_features_per_feature_globally_or_with_a_variance_floor():
    rng = np.random.default_rng(5)
    # one informative-sized feature, one near-empty bin, one constant
    X = np.stack([rng.normal(3.0, 2.0, 400), rng.normal(0.0, 1e-3, 400), np.full(400, 0.5)], axis=1).astype(np.float32)
    y = np.arange(400) % 2
    variances = X.astype(np.float64).var(axis=0)
    for scaling, expected in {
        "per_feature": [1.0, 1.0, 0.0],
        "global": variances / variances.mean(),
        "floored": variances / (variances + 0.3 * variances.mean()),
    }.items():
        svm = SVMClassifier(num_classes=2, scaling=scaling, variance_floor=0.3).fit(X, y)
        np.testing.assert_allclose(svm.train_scaled_.mean(axis=0), 0.0, atol=1e-5)
        np.testing.assert_allclose(svm.train_scaled_.astype(np.float64).var(axis=0), expected, rtol=1e-3, atol=1e-9, err_msg=scaling)


def test_table1_svm_cell_selects_and_fits_on_the_training_performers_frames_alone(tmp_path, monkeypatch):
    from mvvbench.base.content_store import StageWork
    from mvvbench.base.stages import StageInputs
    from mvvbench.experiments import table1

    performers = np.repeat(["p0", "p1", "p2", "p3"], 24)
    pose_class = np.tile(np.arange(8) % 4, 12)
    pose_class[::12] = -1  # unlabelled frames take no part
    histograms = np.random.default_rng(4).normal(size=(96, 2, 3, 4)).astype(np.float32) + pose_class[:, None, None, None]
    histograms[:, 0, 0, 0] = np.arange(96)  # each row names its frame
    features = SimpleNamespace(histograms=histograms, pose_class=pose_class, performer=performers, path="fake")
    monkeypatch.setattr(table1, "load_features", lambda path: features)
    seen = {}
    fit = SVMClassifier.fit

    def recording_fit(self, X, y, groups=None):
        seen.update(frames=np.asarray(X)[:, 0, 0, 0].astype(int), y=np.asarray(y), groups=np.asarray(groups))
        return fit(self, X, y, groups)

    monkeypatch.setattr(SVMClassifier, "fit", recording_fit)
    svm = OmegaConf.to_container(OmegaConf.load(CONF / "classifier" / "svm.yaml"))
    config = {"held_out": ["p3"], "num_classes": 4, "descriptor": "DFT", "svm": svm}
    out = tmp_path / "out"
    out.mkdir()
    table1._classifier_scores(StageInputs(config, {"features": tmp_path}, StageWork(out, tmp_path / "checkpoints"), None))
    training = np.flatnonzero((performers != "p3") & (pose_class >= 0))
    np.testing.assert_array_equal(seen["frames"], training)
    np.testing.assert_array_equal(seen["y"], pose_class[training])
    np.testing.assert_array_equal(seen["groups"], performers[training])
    np.testing.assert_array_equal(np.load(out / "frames.npy"), np.flatnonzero((performers == "p3") & (pose_class >= 0)))
    selection = json.loads((out / table1.SVM_SELECTION_FILE).read_text())
    assert selection["C"] in svm["C_grid"] and 0 < selection["inner_cv_map_pct"] <= 100
    # the cell's evaluation logs the choice beside its MAP
    monkeypatch.setattr(table1, "class_names", lambda capture, num_classes: [f"class_{k}" for k in range(num_classes)])
    evaluated = tmp_path / "evaluated"
    evaluated.mkdir()
    work = StageWork(evaluated, tmp_path / "checkpoints")
    table1._evaluate(StageInputs({"num_classes": 4, "title": "fake"}, {"scores": out, "capture": tmp_path}, work, None))
    metrics = json.loads((evaluated / "metrics.json").read_text())
    assert {name: metrics[f"svm/{name}"] for name in selection} == selection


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
