"""Config values outside their range are refused when the config is composed, before any work,
in one line naming the key and what it accepts (conf/checks.yaml, mvvbench.base.config_checks)."""

import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import cloudpickle
import pytest
from omegaconf import DictConfig, OmegaConf

from mvvbench import cli
from mvvbench.base.config_checks import (
    ConfigValueError,
    Rule,
    check,
    check_overrides,
    load_rules,
)
from mvvbench.base.paths import CONF_DIR

PROFILES = sorted(path.stem for path in (CONF_DIR / "profile").glob("*.yaml"))
# Each command's config with its mandatory values given, as the CLI composes it.
COMMANDS = {
    "run": [],
    "synth": ["output=x.mcap"],
    "features": ["capture=x.mcap", "output=x.npz"],
    "import": ["output=x.mcap", "views=[a.mp4]", "calibration=c.json"],
    "report": [],
    "estimate": ["capture=x.mcap", "model_uri=runs:/r/estimator"],
}
# Further groups each command is composed with: every shipped option.
VARIANTS = {
    "run": [f"experiment={e}" for e in ("table1", "table2", "robustness", "learning_curve")]
    + [f"table1_row={p.stem}" for p in sorted((CONF_DIR / "table1_row").glob("*.yaml"))]
    + [f"table2_method={p.stem}" for p in sorted((CONF_DIR / "table2_method").glob("*.yaml"))]
    + [f"representation={p.stem}" for p in sorted((CONF_DIR / "representation").glob("*.yaml"))]
    + [f"augment={p.stem}" for p in sorted((CONF_DIR / "augment").glob("*.yaml"))],
    "synth": [f"dataset={p.stem}" for p in sorted((CONF_DIR / "dataset").glob("*.yaml"))],
    "features": ["representation=dft"],
}


@pytest.fixture(scope="module")
def command_config(compose_config):
    """``command_config(name, overrides=())``: command ``name``'s config, its mandatory values given."""

    def composed(name: str, overrides: Sequence[str] = ()) -> DictConfig:
        return compose_config(name, [*COMMANDS[name], *overrides])

    return composed


def _refusal(cfg: DictConfig) -> str:
    with pytest.raises(ConfigValueError) as caught:
        check(cfg)
    return str(caught.value)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_shipped_profile_and_option_passes(name, command_config):
    """Each profile with the command's defaults (and each experiment), each other option at the quick profile."""
    profiles = [f"profile={profile}" for profile in PROFILES] if name != "estimate" else [None]  # no profile there
    experiments = [f"experiment={e}" for e in ("table1", "table2", "robustness", "learning_curve")] if name == "run" else []
    for profile in profiles:
        for variant in [None, *experiments]:
            check(command_config(name, [o for o in (profile, variant) if o]))
    for variant in VARIANTS.get(name, []):
        if variant not in experiments:
            check(command_config(name, [variant]))


@pytest.mark.parametrize("experiment", ["table1", "table2", "robustness", "learning_curve"])
def test_every_cell_of_the_shipped_sweeps_passes(experiment, compose_config):
    """The experiment file's own sweep axes at every profile (fold ranges, methods, FC widths from the
    profile); its group axes (table1_row) are composed option by option above."""
    cfg = compose_config("run", [f"experiment={experiment}"], return_hydra_config=True)
    axes = [f"{key}={value}" for key, value in cfg.hydra.sweeper.params.items() if not (CONF_DIR / key).is_dir()]
    assert axes
    for profile in PROFILES:
        check_overrides("run", [f"experiment={experiment}", f"profile={profile}", *axes])


def test_every_rule_names_a_key_that_a_command_has(command_config):
    configs = [command_config(name) for name in COMMANDS] + [command_config("synth", ["dataset=ballet"])]
    configs += [command_config("run", [f"table2_method={method}"]) for method in ("nn", "ple", "gp", "gplvm")]
    configs += [command_config("run", ["table1_row=dft_svm"])]  # the SVM rows compose conf/classifier/svm.yaml
    configs += [command_config("run", ["experiment=robustness"])]  # its sizes: robustness.rom, robustness.folds
    configs += [command_config("run", ["experiment=learning_curve"])]  # its axis: learning_curve.strides
    configs += [command_config("run", ["table2_method=vox"])]  # VOX: its network and its occupancy cube
    present = {key for key in load_rules() for cfg in configs if OmegaConf.select(cfg, key, default=KeyError) is not KeyError}
    assert set(load_rules()) - present == set()


def test_choice_lists_agree_with_the_code():
    from mvvbench.capture.importers.calibration import FORMATS
    from mvvbench.capture.importers.frame_size import (
        PAD_FILLS,
        SIZE_ANCHORS,
        SIZE_MISMATCH_MODES,
    )
    from mvvbench.experiments.estimator_logging import LOG_MODELS
    from mvvbench.models.network import OPTIMIZERS, SCHEDULERS
    from mvvbench.models.trunk import (
        ARCHS,
        DESCRIPTOR_LAYERS,
        LONGITUDE_PADDINGS,
        NORMS,
    )
    from mvvbench.volume import histogram, hull, mattes, projection, threshold

    expected = {
        "train.optimizer": OPTIMIZERS,
        "train.scheduler": SCHEDULERS,
        "train.arch": tuple(ARCHS),
        "train.norm": NORMS,
        "train.longitude_padding": LONGITUDE_PADDINGS,
        "model.descriptor_layer": DESCRIPTOR_LAYERS,
        "tracking.log_models": LOG_MODELS,
        "size_mismatch": SIZE_MISMATCH_MODES,
        "size_anchor": SIZE_ANCHORS,
        "size_pad": PAD_FILLS,
        "calibration_format": ("auto", *FORMATS),
        "representation.matte.source": mattes.MATTE_SOURCES,
        "representation.matte.background_model": mattes.BACKGROUND_MODELS,
        "representation.hull.fusion": hull.FUSIONS,
        "representation.hull.outside": hull.OUTSIDE_POLICIES,
        "representation.histogram.spacing": histogram.SPACINGS,
        "representation.histogram.sampling": histogram.SAMPLINGS,
        "representation.dynthresh.grid": threshold.GRIDS,
        "representation.decode.reduction": ("auto", *projection.REDUCTIONS),
    }
    rules = load_rules()
    for key, choices in expected.items():
        assert set(rules[key].choices) == set(choices), key


@pytest.mark.parametrize(
    ("name", "override", "message"),
    [
        ("run", "train.epochs=-1", "train.epochs = -1: must be an integer >= 1"),
        ("run", "train.epochs=2.5", "train.epochs = 2.5: must be an integer >= 1"),
        ("run", "model.fc=abc", "model.fc = abc: must be an integer >= 1"),
        ("run", "train.lr=0", "train.lr = 0: must be a number > 0"),
        ("run", "train.lr=nan", "train.lr = nan: must be a number > 0"),
        ("run", "table2_method=gplvm embedding.gplvm.learning_rate=-0.1", "embedding.gplvm.learning_rate = -0.1: must be a number > 0"),
        ("run", "train.dropout=1.5", "train.dropout = 1.5: must be a number in [0, 1]"),
        ("run", "train.fc_widths=[32,0]", "train.fc_widths = [32, 0]: must be a list of 2 items, each an integer >= 1"),
        ("run", "representation.histogram.bins=1", "representation.histogram.bins = 1: must be an integer >= 2"),
        ("run", "main_job.sweep_jobs=0", "main_job.sweep_jobs = 0: must be an integer >= 1"),
        (
            "run",
            "experiment=learning_curve learning_curve.strides=[4,0]",
            "learning_curve.strides = [4, 0]: must be a list of items, each an integer >= 1",
        ),
        ("run", "representation.dynthresh.enabled=yes", "representation.dynthresh.enabled = yes: must be true or false"),
        ("run", "profile_name=fast", "profile_name = fast: must be one of paper, quick, smoke, study"),
        ("run", "representation.matte.key.black=1.0", "representation.matte.key.black = 1.0: must be auto, null or a number in [0, 1)"),
        ("synth", "studio.workers=-1", "studio.workers = -1: must be auto or an integer >= 0"),
        ("synth", "studio.workers=many", "studio.workers = many: must be auto or an integer >= 0"),
        ("features", "workers=0", "workers = 0: must be auto or an integer >= 1"),
        ("import", "jpeg_quality=101", "jpeg_quality = 101: must be an integer in [0, 100]"),
        ("report", "report.figures.dpi=0", "report.figures.dpi = 0: must be an integer >= 1"),
        ("estimate", "poll_s=0", "poll_s = 0: must be a number > 0"),
    ],
)
def test_a_value_out_of_range_is_refused_naming_key_and_range(name, override, message, command_config):
    assert _refusal(command_config(name, override.split())) == message


@pytest.mark.parametrize(
    "override",
    [
        "studio.workers=auto",
        "studio.workers=0",
        "train.cnn2_epochs=null",
        "table1_row=dft_svm classifier.gamma=0.5",
        "experiment.fold=3",
        "train.deterministic=true",
    ],
)
def test_values_in_range_pass(override, command_config):
    check(command_config("run", override.split()))


def test_a_swept_value_is_refused_before_anything_runs():
    with pytest.raises(ConfigValueError, match=r"^model\.fc = abc: must be an integer >= 1$"):
        check_overrides("run", ["experiment=table1", "model.fc=1024,abc"])
    with pytest.raises(ConfigValueError, match=r"^experiment\.fold = -1: "):
        check_overrides("run", ["experiment.fold=range(-1,3)"])
    with pytest.raises(ConfigValueError, match=r"^train\.lr = -1: "):  # a group sweep: each option composed
        check_overrides("run", ["representation=spatial,dft", "train.lr=-1"])


def _epochs(cfg) -> int:
    return int(cfg.train.epochs)


def test_each_job_checks_its_own_config_first():
    """A sweep cell's values (the experiment's own axes included) are checked in the job, before the
    task runs; the checked task survives the pickling that hands it to the joblib launcher's workers."""
    task = cloudpickle.loads(cloudpickle.dumps(cli._checked(_epochs)))
    assert task(OmegaConf.create({"train": {"epochs": 3}})) == 3
    with pytest.raises(ConfigValueError, match=r"^train\.epochs = 0: "):
        task(OmegaConf.create({"train": {"epochs": 0}}))


def test_the_estimate_command_checks_its_config():
    from mvvbench.estimate.cli import main

    with pytest.raises(ConfigValueError, match=r"^idle_timeout_s = -1: "):
        main(["x.mcap", "model=runs:/r/estimator", "idle_timeout_s=-1"])


def test_rule_descriptions_read_as_ranges():
    assert Rule("k", type="number", above=0, below=1).describe() == "a number in (0, 1)"
    assert Rule("k", type="int", max=8, also=(None,)).describe() == "null or an integer <= 8"
    assert Rule("k", one_of=("a", "b")).describe() == "one of a, b"
    assert not Rule("k", type="int", min=1).accepts(True)
    assert not Rule("k", type="number").accepts(float("inf"))


def _mvvbench(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mvvbench.cli", *args], cwd=cwd, capture_output=True, text=True, check=False)


def test_cli_refuses_a_bad_value_in_one_line_before_any_work(tmp_path):
    proc = _mvvbench(tmp_path, "run", "experiment=table1", "train.epochs=-1")
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines() == ["mvvbench run: train.epochs = -1: must be an integer >= 1"]
    assert list(tmp_path.iterdir()) == []  # no output folder, no tracking store


def test_cli_refuses_a_bad_swept_value_before_the_sweep_starts(tmp_path):
    proc = _mvvbench(tmp_path, "run", "-m", "experiment=table1", "model.fc=1024,abc")
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines() == ["mvvbench run: model.fc = abc: must be an integer >= 1"]
    assert not (tmp_path / "multirun").exists()
