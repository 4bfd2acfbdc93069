"""The `mvvbench` command: subcommands, help, positional arguments."""

import subprocess
import sys

from config_support import cli_command, cli_environment

from mvvbench.cli import SUBCOMMANDS, _as_overrides, _key_values, main


def test_help_lists_every_subcommand_without_heavy_imports():
    code = (
        "import sys; from mvvbench.cli import main; main(['--help']); "
        "heavy = [m for m in ('torch', 'mlflow', 'hydra', 'cv2', 'lightning') if m in sys.modules]; "
        "print('HEAVY', heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    for name in ("synth", "import", "info", "features", "run", "report"):
        assert f"  {name} " in out
    assert "HEAVY []" in out


def test_unknown_subcommand_exits_with_usage():
    proc = subprocess.run([sys.executable, "-m", "mvvbench.cli", "frobnicate"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "unknown subcommand 'frobnicate'" in proc.stderr


def test_key_value_arguments_without_a_subcommand_configure_the_main_job(monkeypatch):
    """`mvvbench profile=study` runs the main job at that profile; a profile that does not exist
    is one line naming it and the ones that do, before anything is synthesised."""
    import mvvbench.cli as cli

    received = []
    monkeypatch.setattr(cli, "_main_job", lambda: received.append)
    main(["profile=study", "main_job.sweep_jobs=1"])
    assert received == [["profile=study", "main_job.sweep_jobs=1"]]
    proc = subprocess.run([sys.executable, "-m", "mvvbench.cli", "profile=nope"], capture_output=True, text=True)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert "profile/nope" in proc.stderr and "study" in proc.stderr


def test_a_main_job_value_out_of_range_is_refused_before_anything_is_synthesised(tmp_path):
    proc = subprocess.run(cli_command("main_job.sweep_jobs=abc"), capture_output=True, text=True, cwd=tmp_path, env=cli_environment())
    assert proc.returncode == 1
    assert proc.stderr.strip() == "mvvbench: main_job.sweep_jobs = abc: must be an integer >= 1"
    assert list(tmp_path.iterdir()) == []


def test_positional_arguments_become_named_overrides():
    assert _as_overrides(SUBCOMMANDS["features"], ["rom.mcap", "output=f.npz"]) == ["capture=rom.mcap", "output=f.npz"]
    assert _as_overrides(SUBCOMMANDS["report"], ["sqlite:///m.db"]) == ["tracking_uri=sqlite:///m.db"]


def test_hydra_flag_values_are_not_taken_as_positionals():
    assert _as_overrides(SUBCOMMANDS["report"], ["--cfg", "job"]) == ["--cfg", "job"]
    assert _as_overrides(SUBCOMMANDS["features"], ["-m", "a.mcap"]) == ["-m", "capture=a.mcap"]


def test_key_values_drop_hydra_flags_and_their_values():
    assert _key_values(["-m", "--cfg", "job", "experiment=table1", "--info", "config", "a=1"]) == ["experiment=table1", "a=1"]


def test_the_debug_flag_is_taken_out_wherever_it_stands(capsys):
    main(["--debug", "--help"])
    assert capsys.readouterr().out.startswith("usage: mvvbench [--debug]")
    main(["synth", "--debug", "-h"])
    assert capsys.readouterr().out.startswith("usage: mvvbench synth ")
