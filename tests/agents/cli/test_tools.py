"""Every tool is a ``vfl`` subcommand (``vfl soak``, ``vfl readme``, ``vfl profile``,
``vfl baselines-report``, ``vfl rllib-throughput``, ``vfl architecture``), with ``--help``;
``python -m agents.cli`` reaches it too (the one command line: the tools' modules have no
``python -m`` entry of their own)."""

import subprocess
import sys

import pytest

from agents.cli import main as vfl

TOOLS = {"soak": "--num-envs", "readme": "section", "profile": "--vector-ratio",
         "baselines-report": "--quick", "rllib-throughput": "ppo", "architecture": "--out"}


@pytest.mark.parametrize("command,flag", sorted(TOOLS.items()))
def test_every_tool_is_a_vfl_subcommand_with_help(command, flag, capsys):
    with pytest.raises(SystemExit) as exit_:
        vfl([command, "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: vfl {command}") and flag in out


def test_vfl_readme_replaces_a_section(tmp_path):
    path, body = tmp_path / "page.md", tmp_path / "body.md"
    path.write_text("a\n<!-- begin: t -->\nold\n<!-- end: t -->\nb\n")
    body.write_text("new\n")
    assert vfl(["readme", str(path), "t", "--from", str(body)]) == 0
    assert path.read_text() == "a\n<!-- begin: t -->\nnew\n<!-- end: t -->\nb\n"
    with pytest.raises(SystemExit, match="vfl readme: "):
        vfl(["readme", str(path), "missing", "--from", str(body)])


def test_python_m_reaches_the_same_command():
    out = subprocess.run([sys.executable, "-m", "agents.cli", "soak", "--help"], capture_output=True,
                         text=True, check=True).stdout
    assert out.startswith("usage: vfl soak")
    out = subprocess.run([sys.executable, "-m", "agents.cli", "--help"], capture_output=True, text=True,
                         check=True).stdout
    assert out.startswith("usage: vfl ")
