"""An installed wheel works with no checkout: config and joint maps ship inside the package.

The wheel is built from a copy of the package's sources (so the shared working tree gets no
``build/`` folder), installed with ``--no-deps`` into a fresh venv whose only way to the
dependencies is a ``.pth`` line naming this interpreter's site-packages. Directories added by a
``.pth`` line do not have their own ``.pth`` files processed, so the checkout's editable finder
is not active there: the new venv imports its own installed copy.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from mvvbench.base.paths import CONF_ENV_VAR, conf_dir

REPO = Path(__file__).resolve().parents[1]


def _run(command: list[str], cwd: Path, env: dict[str, str], timeout: float = 300) -> str:
    """Run ``command``; fail the test with its output when it exits non-zero. Returns stdout."""
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{command} exited {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done.stdout


@dataclass(frozen=True)
class Installed:
    """The built wheel, the fresh venv it went into, and an environment without checkout overrides."""

    wheel: Path
    venv: Path
    env: dict[str, str]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Installed:
    """Build the wheel from a copy of the sources and install it into a fresh venv."""
    root = tmp_path_factory.mktemp("wheel")
    source = root / "src"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, source / name)
    shutil.copytree(REPO / "mvvbench", source / "mvvbench", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))

    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", CONF_ENV_VAR)}
    wheels = root / "wheels"
    pip = [sys.executable, "-m", "pip"]
    # This environment's setuptools builds it when there is one (no download); else pip's isolated build.
    isolation = ["--no-build-isolation"] if importlib.util.find_spec("setuptools") else []
    _run([*pip, "wheel", "--no-deps", *isolation, "-q", "-w", str(wheels), str(source)], root, env)
    (wheel,) = wheels.glob("mvvbench-*.whl")

    target = root / "venv"
    venv.EnvBuilder(with_pip=False).create(target)
    python = target / "bin" / "python"
    _run([*pip, "--python", str(python), "install", "--no-deps", "--no-index", "-q", str(wheel)], root, env)
    site = Path(_run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], root, env).strip())
    (site / "mvvbench_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return Installed(wheel, target, env)


@pytest.mark.slow
def test_wheel_holds_every_config_yaml(installed) -> None:
    shipped = {f"mvvbench/conf/{p.relative_to(REPO / 'mvvbench' / 'conf')}" for p in (REPO / "mvvbench" / "conf").rglob("*.yaml")}
    with zipfile.ZipFile(installed.wheel) as wheel:
        listed = {name for name in wheel.namelist() if name.endswith(".yaml")}
    assert shipped and shipped == listed


@pytest.mark.slow
def test_installed_package_is_the_wheel_not_the_checkout(installed) -> None:
    target, env = installed.venv, installed.env
    python = str(target / "bin" / "python")
    found = _run(
        [python, "-c", "import mvvbench, mvvbench.base.paths as p; print(mvvbench.__file__); print(p.CONF_DIR)"], target, env
    ).split()
    package_file, conf_dir = (Path(line).resolve() for line in found)
    assert package_file.is_relative_to(target.resolve()), package_file
    assert conf_dir.is_relative_to(target.resolve()), conf_dir
    assert (conf_dir / "synth.yaml").is_file() and (conf_dir / "bvh" / "cmu.yaml").is_file()


@pytest.mark.slow
def test_synth_and_info_run_from_an_empty_folder(installed, tmp_path) -> None:
    target, env = installed.venv, installed.env
    empty = tmp_path / "empty"
    empty.mkdir()
    mvvbench = str(target / "bin" / "mvvbench")
    _run([mvvbench, "synth", "dataset=rom", "profile=smoke", "output=x.mcap"], empty, env)
    assert (empty / "x.mcap").stat().st_size > 0
    summary = _run([mvvbench, "info", "x.mcap"], empty, env)
    assert "valid" in summary and "/mocap/skeleton" in summary


@pytest.mark.slow
def test_joint_maps_load_from_the_installed_package(installed) -> None:
    code = "from mvvbench.skeleton.bvh_joint_maps import load_joint_map; m = load_joint_map('cmu'); print(m.name, m.joints['left_toe'][0].joint)"
    name, left_toe = _run([str(installed.venv / "bin" / "python"), "-c", code], installed.venv, installed.env).split()
    assert Path(name).resolve().is_relative_to(installed.venv.resolve()) and left_toe == "LeftToeBase"


def test_conf_dir_is_the_packaged_folder_unless_the_environment_names_another(monkeypatch, tmp_path):
    monkeypatch.delenv(CONF_ENV_VAR, raising=False)
    assert conf_dir() == (REPO / "mvvbench" / "conf").resolve() == (REPO / "conf").resolve()
    monkeypatch.setenv(CONF_ENV_VAR, str(tmp_path))
    assert conf_dir() == tmp_path.resolve()


def test_named_joint_maps_come_from_MVVBENCH_CONF_when_set(tmp_path):
    (tmp_path / "bvh").mkdir()
    shutil.copy2(REPO / "conf" / "bvh" / "cmu.yaml", tmp_path / "bvh" / "studio.yaml")
    env = {**os.environ, CONF_ENV_VAR: str(tmp_path)}
    code = "from mvvbench.skeleton.bvh_joint_maps import load_joint_map; print(load_joint_map('studio').name)"
    assert Path(_run([sys.executable, "-c", code], tmp_path, env).strip()) == tmp_path.resolve() / "bvh" / "studio.yaml"
