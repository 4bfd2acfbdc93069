"""Table 2's MEAN and ORACLE rows, the fold split and the pose-dependent root offset.

The floor and the ceiling run through the same split, placement and evaluation as the
methods, at the smoke profile on real (tiny) Ballet captures and without a ROM capture or a
CNN1, which they do not need.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from config_support import smoke_workspace_overrides
from omegaconf import OmegaConf

from mvvbench.embeddings.root_offset import PoseRootOffset
from mvvbench.embeddings.yaw import about_vertical, with_root_yaw
from mvvbench.experiments.table2 import _held_out_sequences
from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.kinematics import forward_kinematics_per_frame

SEQUENCES = ["arabesque", "plie", "port_de_bras", "releve", "turns"]


def test_the_paper_fold_tests_on_the_last_sequence_and_the_folds_leave_each_one_out():
    def held(**experiment):
        cfg = OmegaConf.create({"experiment": {"ballet_test_sequences": 1, **experiment}})
        return _held_out_sequences(cfg, SEQUENCES)

    assert held(fold="paper", ballet_folds=5) == ("paper", ["turns"])
    folds = [held(fold=k, ballet_folds=5) for k in range(5)]
    assert [f for f, _ in folds] == ["0", "1", "2", "3", "4"]
    assert sorted(n for _, names in folds for n in names) == SEQUENCES
    with pytest.raises(ValueError, match="fold"):
        held(fold=5, ballet_folds=5)


@pytest.mark.parametrize("method", ["nn", "ple", "gp", "gplvm", "reg", "mean", "oracle"])
def test_a_table2_method_composes_its_own_embedding_only(method, compose_config):
    cfg = compose_config("run", ["experiment=table2", f"table2_method={method}"])
    assert cfg.table2.method == method.upper()
    if method in ("nn", "ple", "gp", "gplvm"):
        assert cfg.embedding.method == method and set(cfg.embedding) == {"method", "description", method}
    else:
        assert cfg.get("embedding") is None


def test_a_table2_row_whose_kind_does_not_match_what_it_composes_is_refused(compose_config):
    from mvvbench.experiments.table2 import build_cell

    for overrides, wanted in (
        (["table2_method=mean", "table2.kind=embedding"], "is an embedding but composes no estimator"),
        (["table2_method=gp", "table2.kind=regression"], "composes the embedding gp"),
        (["table2_method=nn", "table2.kind=ensemble"], "kind must be one of"),
        (["table2_method=nn", "table2.rotations=sometimes"], "rotations must be true or false"),
    ):
        with pytest.raises(ValueError, match=wanted):
            build_cell(compose_config("run", ["experiment=table2", *overrides]), cache=None)


def _random_poses(rng: np.random.Generator, count: int) -> np.ndarray:
    q = quat.from_axis_angle(rng.normal(0, 0.5, (count, 21, 3)))
    return with_root_yaw(q, rng.uniform(-np.pi, np.pi, count))


def test_the_pose_root_offset_learns_a_pose_dependent_offset_that_turns_with_the_facing():
    rng = np.random.default_rng(0)
    bones = rng.normal(0, 0.2, (21, 3))

    def offset(q):  # hips - centroid: minus a third of the joints' mean offset from the hips
        positions, _ = forward_kinematics_per_frame(np.broadcast_to(bones, (len(q), 21, 3)), q, np.zeros((len(q), 3)))
        return -positions.mean(axis=1) / 3

    train, test = _random_poses(rng, 400), _random_poses(rng, 50)
    hips = rng.normal(0, 1, (400, 3))
    model = PoseRootOffset(alpha=1e-6).fit(train, bones, hips, hips - offset(train))
    np.testing.assert_allclose(model.predict(test, bones), offset(test), atol=1e-6)
    turned = test.copy()
    turned[:, 0] = quat.multiply(about_vertical(np.full(50, 0.7)), test[:, 0])
    c, s = np.cos(0.7), np.sin(0.7)
    np.testing.assert_allclose(
        model.predict(turned, bones), model.predict(test, bones) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T, atol=1e-9
    )


@pytest.fixture(scope="module")
def smoke_ballet(tmp_path_factory, compose_config) -> Path:
    from mvvbench.studio import synthesise

    root = tmp_path_factory.mktemp("table2_floors")
    synthesise(compose_config("synth", ["dataset=ballet", "profile=smoke", "output=unused"]), root / "data" / "ballet")
    return root


@pytest.mark.slow
@pytest.mark.parametrize("fold", ["paper", "0"])
def test_mean_and_oracle_cells_run_without_cnn1_and_bracket_each_other(smoke_ballet, fold, monkeypatch, compose_config):
    from mvvbench.base import tracking_store
    from mvvbench.experiments.runner import run_cell

    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.delenv("MLFLOW_RUN_ID", raising=False)
    root = smoke_ballet
    overrides = [
        "experiment=table2",
        *smoke_workspace_overrides(root, f"sqlite:///{root}/mlflow.db"),
        f"++experiment.fold={fold}",
        "++experiment.ballet_folds=5",
    ]
    assert not (root / "data" / "rom.mcap").exists()
    results = {}
    for method in ("MEAN", "ORACLE"):
        cfg = compose_config("run", [*overrides, f"table2_method={method.lower()}"])
        result = run_cell(cfg)
        run = tracking_store.client_for(f"sqlite:///{root}/mlflow.db").get_run(result.run_id)
        assert run.data.params["fold"] == fold and run.data.params["method"] == method
        tested = "turns" if fold == "paper" else "arabesque"
        assert run.data.tags["mvvbench.capture_path"].endswith(f"{tested}.mcap")
        results[method] = result.metrics
    mean, oracle = results["MEAN"], results["ORACLE"]
    for metrics in results.values():
        assert {"angle_error_nonroot_deg", "position_error_yaw_aligned_mm", "root_yaw_error_deg"} <= set(metrics)
    assert oracle["root_yaw_error_deg"] == pytest.approx(0.0, abs=1e-6), "the ceiling is given the true facing"
    assert oracle["angle_error_nonroot_deg"] <= mean["angle_error_nonroot_deg"]
    assert oracle["position_error_yaw_aligned_mm"] < mean["position_error_yaw_aligned_mm"]
    # The smoke profile's 10 cm voxels and 32 bins are too coarse to read the facing from (~60-80 deg
    # off); the estimate's accuracy is tested on synthetic histograms and measured at the quick profile.
    assert 0.0 <= mean["root_yaw_error_deg"] <= 180.0
