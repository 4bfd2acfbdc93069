"""Embeddings, the SVM and the root offset follow scikit-learn's estimator conventions.

scikit-learn's own checks run on every estimator (``parametrize_with_checks``); those that
cannot apply are listed, with the reason, in ``_expected_failed_checks`` and run as strict
xfails, so a check that starts to pass shows up. Most of them fit on scikit-learn's generic
data, whose 1-D ``y`` is no pose: the conventions they would cover (fit returns self, does not
touch the parameters, refits the same, survives pickling, ``n_features_in_``) are tested here
on pose targets instead.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import NotFittedError as SklearnNotFittedError
from sklearn.utils.estimator_checks import check_estimators_unfitted, parametrize_with_checks
from sklearn.utils.validation import check_is_fitted
from support.synthetic import smooth_pose_mapping

from mvvbench.embeddings import (
    NearestNeighbourEmbedding,
    NotFittedError,
    PiecewiseLinearEmbedding,
    SVMClassifier,
    predicts_std,
)
from mvvbench.embeddings.gp_regression import GaussianProcessEmbedding
from mvvbench.embeddings.gplvm import GPLVMEmbedding
from mvvbench.embeddings.root_offset import PoseRootOffset
from mvvbench.skeleton.joints import Skeleton

pytest.importorskip("sklearn", minversion="1.6", reason="expected_failed_checks needs scikit-learn >= 1.6")


def _embeddings() -> list[BaseEstimator]:
    """One small, fast instance of each embedding (GP and GP-LVM with a few iterations, on the CPU)."""
    return [
        NearestNeighbourEmbedding(),
        PiecewiseLinearEmbedding(neighbours=3, graph_neighbours=3),
        GaussianProcessEmbedding(variant="exact", pca_dims=4, iterations=3, device="cpu"),
        GaussianProcessEmbedding(variant="sparse", pca_dims=4, inducing_points=8, iterations=3, device="cpu"),
        GPLVMEmbedding(pca_dims=4, latent_dims=2, inducing_points=8, iterations=3, batch_size=16, inference_steps=2, device="cpu"),
    ]


_POSE_TARGETS = "fit takes (N, 21, 4) wxyz pose targets; the check's generic 1-D y is not a pose"
_FITS_GENERIC_DATA = (
    "check_complex_data",
    "check_dict_unchanged",
    "check_dont_overwrite_parameters",
    "check_dtype_object",
    "check_estimators_dtypes",
    "check_estimators_empty_data_messages",
    "check_estimators_fit_returns_self",
    "check_estimators_nan_inf",
    "check_estimators_overwrite_params",
    "check_estimators_pickle",
    "check_f_contiguous_array_estimator",
    "check_fit2d_1feature",
    "check_fit2d_1sample",
    "check_fit2d_predict1d",
    "check_fit_check_is_fitted",
    "check_fit_idempotent",
    "check_fit_score_takes_y",
    "check_methods_sample_order_invariance",
    "check_methods_subset_invariance",
    "check_n_features_in",
    "check_n_features_in_after_fitting",
    "check_pipeline_consistency",
    "check_positive_only_tag_during_fit",
    "check_readonly_memmap_input",
    "check_estimator_sparse_array",
    "check_estimator_sparse_matrix",
    "check_estimator_sparse_tag",
)
_DENSE_ONLY = "inputs are dense descriptors or histograms; a sparse matrix is refused but not by name"
_CLASS_INDICES = "y must be int class indices in [0, num_classes) (Table 1's classes), not arbitrary labels"
_SVM_EXPECTED_FAILURES = {
    "check_classifiers_classes": _CLASS_INDICES + " (the check uses string labels)",
    "check_dtype_object": _CLASS_INDICES + " (the check's labels reach num_classes)",
    "check_estimators_nan_inf": _CLASS_INDICES + " (the check's y is float)",
    "check_complex_data": _CLASS_INDICES + " (y is refused before X is looked at)",
    "check_classifiers_regression_target": _CLASS_INDICES + " (refused, but not as 'Unknown label type')",
    "check_requires_y_none": _CLASS_INDICES + " (y=None is refused, but not with scikit-learn's message)",
    "check_supervised_y_2d": _CLASS_INDICES + " (a (N, 1) column is refused rather than ravelled)",
    "check_classifiers_train": (
        "decision_function has one column per class of num_classes (the MAP's input), also for two classes, "
        "where scikit-learn expects one margin"
    ),
    "check_estimator_sparse_array": _DENSE_ONLY,
    "check_estimator_sparse_matrix": _DENSE_ONLY,
    "check_estimator_sparse_tag": _DENSE_ONLY,
}


def _expected_failed_checks(estimator: BaseEstimator) -> dict[str, str]:
    if isinstance(estimator, SVMClassifier):
        return _SVM_EXPECTED_FAILURES
    reasons = dict.fromkeys(_FITS_GENERIC_DATA, _POSE_TARGETS)
    sparse = [name for name in _SVM_EXPECTED_FAILURES if "sparse" in name]
    reasons.update({name: f"{_DENSE_ONLY}; and {_POSE_TARGETS}" for name in sparse})
    return reasons


@parametrize_with_checks([*_embeddings(), SVMClassifier(num_classes=3)], expected_failed_checks=_expected_failed_checks, xfail_strict=True)
def test_scikit_learn_estimator_checks(estimator, check):
    check(estimator)


def _pairs() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    descriptors, poses = smooth_pose_mapping(40, descriptor_dims=6, latent_dims=2, seed=0)
    queries, _ = smooth_pose_mapping(5, descriptor_dims=6, latent_dims=2, seed=1)
    return descriptors, poses, queries


def _ids(estimators: list[BaseEstimator]) -> list[str]:
    return [f"{type(e).__name__}-{getattr(e, 'variant', '')}".rstrip("-") for e in estimators]


@pytest.mark.parametrize("embedding", _embeddings(), ids=_ids(_embeddings()))
def test_embedding_fit_follows_the_estimator_contract_on_pose_targets(embedding):
    descriptors, poses, queries = _pairs()
    params = embedding.get_params()
    public_before = {k for k in vars(embedding) if not k.endswith("_")}
    with pytest.raises(NotFittedError):
        embedding.predict(queries)
    assert embedding.fit(descriptors, poses) is embedding
    check_is_fitted(embedding)
    assert embedding.get_params() == params, "fit must not change a parameter"
    assert {k for k in vars(embedding) if not k.startswith("_") and not k.endswith("_")} == public_before
    assert embedding.n_features_in_ == descriptors.shape[1]
    first = embedding.predict(queries)
    np.testing.assert_array_equal(embedding.fit(descriptors, poses).predict(queries), first)
    np.testing.assert_allclose(pickle.loads(pickle.dumps(embedding)).predict(queries), first, atol=1e-6)
    unfitted = clone(embedding)
    assert unfitted.get_params() == params
    with pytest.raises(NotFittedError):
        unfitted.predict(queries)


@pytest.mark.parametrize("embedding", _embeddings(), ids=_ids(_embeddings()))
def test_gp_variants_return_a_predictive_std_beside_the_same_mean(embedding):
    descriptors, poses, queries = _pairs()
    embedding.fit(descriptors, poses)
    if not predicts_std(embedding):
        assert isinstance(embedding, (NearestNeighbourEmbedding, PiecewiseLinearEmbedding))
        return
    mean, std = embedding.predict(queries, return_std=True)
    np.testing.assert_array_equal(mean, embedding.predict(queries))
    assert std.shape == (len(queries),) and (std >= 0).all()


def test_not_fitted_error_is_scikit_learns_a_value_error_and_an_attribute_error():
    assert NotFittedError is SklearnNotFittedError
    assert issubclass(NotFittedError, ValueError) and issubclass(NotFittedError, AttributeError)
    # so hasattr() reads an unfitted estimator's fitted-state property as absent
    assert not hasattr(GaussianProcessEmbedding(), "hyperparameters_")


@pytest.mark.parametrize(
    ("estimator", "bad"),
    [
        (PiecewiseLinearEmbedding(), {"neighbours": 0}),
        (GaussianProcessEmbedding(), {"variant": "dense"}),
        (GPLVMEmbedding(), {"inference_steps": -1}),
        (SVMClassifier(num_classes=3), {"num_classes": 1}),
        (SVMClassifier(num_classes=3), {"scaling": "rank"}),
        (SVMClassifier(num_classes=3), {"variance_floor": -0.1}),
        (SVMClassifier(num_classes=3), {"inner_folds": 1}),
        (SVMClassifier(num_classes=3), {"C_grid": [1.0, 0.0]}),
        (PoseRootOffset(), {"alpha": 0.0}),
    ],
    ids=["PLE", "GP", "GPLVM", "SVM", "SVM-scaling", "SVM-variance_floor", "SVM-inner_folds", "SVM-C_grid", "PoseRootOffset"],
)
def test_init_and_set_params_store_bad_values_and_fit_names_them(estimator, bad):
    [(name, value)] = bad.items()
    assert type(estimator)(**{**estimator.get_params(), **bad}).get_params()[name] == value
    estimator.set_params(**bad)
    descriptors, poses, _ = _pairs()
    with pytest.raises(ValueError, match=name):
        if isinstance(estimator, SVMClassifier):
            estimator.fit(descriptors, np.arange(len(descriptors)) % 2)
        elif isinstance(estimator, PoseRootOffset):
            estimator.fit(poses, Skeleton.standard(1.7).offsets, np.zeros((len(poses), 3)), np.zeros((len(poses), 3)))
        else:
            estimator.fit(descriptors, poses)


def test_set_params_changes_what_the_next_fit_does():
    descriptors, poses, queries = _pairs()
    ple = PiecewiseLinearEmbedding().fit(descriptors, poses)
    assert ple.neighbour_weights(queries)[0].shape == (5, 5)
    assert ple.set_params(neighbours=2).fit(descriptors, poses).neighbour_weights(queries)[0].shape == (5, 2)


def test_pose_root_offset_clones_and_is_fitted_like_an_estimator():
    _, poses, _ = _pairs()
    bones = Skeleton.standard(1.7).offsets
    hips = np.random.default_rng(2).normal(size=(len(poses), 3))
    model = PoseRootOffset(alpha=0.5)
    with pytest.raises(NotFittedError):
        model.predict(poses, bones)
    model.fit(poses, bones, hips, hips + 0.1)
    check_is_fitted(model)
    assert clone(model).get_params() == {"alpha": 0.5}
    with pytest.raises(NotFittedError):
        clone(model).predict(poses, bones)


def test_pose_root_offset_before_fit_raises_not_fitted_error_as_scikit_learn_calls_it():
    # scikit-learn's own check calls predict(X) with one argument: the bone offsets default to the fitted ones.
    check_estimators_unfitted("PoseRootOffset", PoseRootOffset())
    _, poses, _ = _pairs()
    with pytest.raises(NotFittedError):
        PoseRootOffset().predict(poses)


def test_pose_root_offset_predicts_with_the_training_bones_when_given_none():
    _, poses, _ = _pairs()
    bones = np.stack([Skeleton.standard(height).offsets for height in np.linspace(1.6, 1.8, len(poses))])
    hips = np.random.default_rng(3).normal(size=(len(poses), 3))
    model = PoseRootOffset().fit(poses, bones, hips, hips + 0.1)
    np.testing.assert_allclose(model.bone_offsets_, bones.mean(axis=0))
    np.testing.assert_array_equal(model.predict(poses[:5]), model.predict(poses[:5], bones.mean(axis=0)))


def test_pose_root_offset_refuses_no_frames_and_non_finite_centroids():
    _, poses, _ = _pairs()
    bones = Skeleton.standard(1.7).offsets
    hips = np.random.default_rng(4).normal(size=(len(poses), 3))
    with pytest.raises(ValueError, match="at least one training frame"):
        PoseRootOffset().fit(poses[:0], bones, hips[:0], hips[:0])
    centroids = hips + 0.1
    centroids[[3, 7]] = np.nan  # empty hulls
    with pytest.raises(ValueError, match=r"centroids of 2 of 40 frames are not finite, the first at frame 3 \(an empty hull"):
        PoseRootOffset().fit(poses, bones, hips, centroids)
    hips[5, 2] = np.inf
    with pytest.raises(ValueError, match="hips of 1 of 40 frames are not finite, the first at frame 5"):
        PoseRootOffset().fit(poses, bones, hips, hips + 0.1)
