"""The command line frame."""

import subprocess
import sys

from opencsi.commands.cli import SUBCOMMANDS, main


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "opencsi", *args], capture_output=True, text=True)


def test_help_lists_every_subcommand():
    out = run_cli("--help")
    assert out.returncode == 0
    for name in SUBCOMMANDS:
        assert name in out.stdout


def test_config_check_on_a_typo_prints_file_key_and_known_keys_and_exits_2(tmp_path):
    p = tmp_path / "typo.toml"
    p.write_text("[robot]\nulr = 'sim://'\n")
    out = run_cli("config", "check", str(p))
    assert out.returncode == 2
    assert str(p) in out.stderr and "robot.ulr" in out.stderr and "url" in out.stderr
    assert "Traceback" not in out.stderr


def test_config_show_prints_the_resolved_config(capsys):
    assert main(["config", "show", "--backend", "sim"]) == 0
    assert 'backend = "sim"' in capsys.readouterr().out
