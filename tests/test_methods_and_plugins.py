"""What a row is comes from its config file, and plug-ins' config folders join Hydra's search path."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from config_support import table2_declaration

from mvvbench.base.methods import (
    MethodDeclarationError,
    Table1Row,
    Table2Method,
    table2_method,
    table2_method_of_params,
)
from mvvbench.base.paths import CONF_DIR
from mvvbench.base.plugins import installed_search_path, with_plugin_search_path


@pytest.mark.parametrize("option", sorted(p.stem for p in (CONF_DIR / "table2_method").glob("*.yaml")))
def test_every_packaged_table2_row_declares_what_it_is(option, compose_config):
    method = table2_method(compose_config("run", ["experiment=table2", f"table2_method={option}"]).table2)
    assert method.kind in ("embedding", "regression", "floor", "oracle", "volumetric")
    assert method.rotations == (method.kind != "regression"), "CNN2 regresses positions; every other row estimates rotations"
    assert method.probabilistic == (method.name in ("GP", "GPLVM"))
    assert table2_method_of_params(table2_declaration(method.name), "r") == method, "the logged params read back as the declaration"


def test_a_declaration_that_says_too_little_is_refused_with_what_is_missing():
    with pytest.raises(MethodDeclarationError, match="kind must be one of"):
        Table2Method("FOO", "ensemble", False, True)
    with pytest.raises(MethodDeclarationError, match="needs a name"):
        Table2Method("", "floor", False, True)
    with pytest.raises(MethodDeclarationError, match="run r1: no kind, probabilistic, rotations param"):
        table2_method_of_params({"method": "NN"}, "r1")
    with pytest.raises(MethodDeclarationError, match="DFT inputs have no softmax"):
        Table1Row("DFT+SOFTMAX", "DFT", "softmax")
    with pytest.raises(MethodDeclarationError, match="descriptor must be one of"):
        Table1Row("HOG+SVM", "HOG", "SVM")


def test_only_oracles_are_not_estimators_and_only_floors_and_oracles_are_references():
    kinds = {kind: Table2Method("X", kind, False, True) for kind in ("embedding", "regression", "floor", "oracle", "volumetric")}
    assert [k for k, m in kinds.items() if not m.is_estimator] == ["oracle"]
    assert [k for k, m in kinds.items() if m.is_reference] == ["floor", "oracle"]
    assert [k for k, m in kinds.items() if m.uses_cnn1] == ["embedding"]
    assert [k for k, m in kinds.items() if m.representation_kind == "cube"] == ["volumetric"], "only VOX reads the cube"


def test_any_scikit_learn_classifier_scores_every_class_and_one_it_never_saw_lowest():
    from sklearn.linear_model import LogisticRegression

    from mvvbench.embeddings import class_scores, fit_classifier, make_classifier

    rng = np.random.default_rng(0)
    X = rng.normal(size=(60, 4)) + np.repeat(np.eye(4)[:3] * 3, 20, axis=0)
    y = np.repeat([0, 1, 3], 20)  # class 2 of 4 never seen in training
    classifier = make_classifier({"name": "logistic", "_target_": "sklearn.linear_model.LogisticRegression"}, num_classes=4)
    assert isinstance(classifier, LogisticRegression), "num_classes goes only to a classifier that takes it"
    fit_classifier(classifier, X, y, groups=np.zeros(60))  # its fit takes no groups: they are not passed
    scores = class_scores(classifier, X, 4)
    assert scores.shape == (60, 4)
    assert np.all(scores[:, 2] < np.delete(scores, 2, axis=1).min(axis=1))
    assert np.mean(np.argmax(scores, axis=1) == y) > 0.9


def _installed_plugin(root, name: str = "mvvplug") -> None:
    distribution = root / f"{name}-0.1.dist-info"
    distribution.mkdir()
    (distribution / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (distribution / "entry_points.txt").write_text(f"[mvvbench.conf]\n{name} = {name}.conf\n")


def test_an_installed_plugin_joins_the_search_path_after_the_command_lines(tmp_path, monkeypatch):
    assert with_plugin_search_path(["a=1"]) == ["a=1"], "no plug-in installed: the overrides as given"
    _installed_plugin(tmp_path)
    monkeypatch.setattr(sys, "path", [str(tmp_path), *sys.path])
    assert installed_search_path() == ["pkg://mvvplug.conf"]
    assert with_plugin_search_path(["a=1"]) == ["a=1", "hydra.searchpath=[pkg://mvvplug.conf]"]
    given = with_plugin_search_path(["hydra.searchpath=[file:///x/conf]", "b=2"])
    assert given == ["b=2", "hydra.searchpath=[file:///x/conf,pkg://mvvplug.conf]"]


def test_a_row_on_the_search_path_composes_beside_the_packaged_ones(tmp_path, compose_config):
    rows = tmp_path / "conf" / "table2_method"
    rows.mkdir(parents=True)
    (rows / "median.yaml").write_text("# @package _global_\ntable2:\n  method: MEDIAN\n  kind: floor\n")
    cfg = compose_config("run", [f"hydra.searchpath=[file://{tmp_path / 'conf'}]", "experiment=table2", "table2_method=median"])
    assert table2_method(cfg.table2) == Table2Method("MEDIAN", "floor", probabilistic=False, rotations=True), (
        "run.yaml's defaults fill the rest"
    )
