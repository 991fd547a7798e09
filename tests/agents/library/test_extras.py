"""A command that needs an extra which is not installed ends with one line naming the extra."""

import builtins
import sys

import pytest

from agents.cli import extras, main


def _block(monkeypatch, *names):
    """Make ``import NAME`` fail as it does when NAME is not installed (and find_spec say so)."""
    real_import = builtins.__import__
    real_find = extras.importlib.util.find_spec

    def fake_import(name, *args, **kwargs):
        if name.partition(".")[0] in names:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return real_import(name, *args, **kwargs)

    def fake_find(name, *args, **kwargs):
        return None if name.partition(".")[0] in names else real_find(name, *args, **kwargs)

    for loaded in [m for m in sys.modules if m.partition(".")[0] in names]:
        monkeypatch.delitem(sys.modules, loaded)
    monkeypatch.setattr(builtins, "__import__", fake_import)
    monkeypatch.setattr(extras.importlib.util, "find_spec", fake_find)


def _one_line(exc_info) -> str:
    text = str(exc_info.value.code)
    assert "\n" not in text and "Traceback" not in text
    return text


def test_the_shipped_followers_run_without_the_train_extra(monkeypatch, capsys):
    """The default set holds pretrained: its actor is read from the files (agents.policies.saved)."""
    _block(monkeypatch, "stable_baselines3", "torch")
    assert main(["evaluate", "--seeds", "1", "--noise", "0", "--maneuvers", "paper", "--slots", "1.5,1",
                 "--max-steps", "40", "--policies", "pretrained", "pretrained-ppo", "observer",
                 "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "| pretrained |" in out and "| pretrained-ppo |" in out
    assert "torch" not in sys.modules and "stable_baselines3" not in sys.modules


def test_evaluate_names_the_train_extra_for_a_model_it_cannot_read(monkeypatch, tmp_path):
    _block(monkeypatch, "stable_baselines3", "torch")
    (tmp_path / "odd.zip").write_bytes(b"not a zip")
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--seeds", "1", "--noise", "0", "--policies", f"sb3:{tmp_path / 'odd.zip'}",
              "observer"])
    line = _one_line(exc)
    assert line.startswith(f"vfl evaluate: --policies sb3:{tmp_path / 'odd.zip'} needs stable_baselines3 "
                           "and torch")
    assert 'pip install "vfl-env[train]"' in line


def test_train_names_the_train_extra_before_any_work(monkeypatch, tmp_path):
    _block(monkeypatch, "stable_baselines3")
    with pytest.raises(SystemExit) as exc:
        main(["train", "--total-timesteps", "64", "--save-dir", str(tmp_path / "run")])
    assert _one_line(exc) == ('vfl train: needs stable_baselines3, not installed: '
                              'pip install "vfl-env[train]"')
    assert not (tmp_path / "run").exists()


def test_a_missing_module_raised_later_is_one_line_too(monkeypatch):
    """The central catch in ``main``: a ModuleNotFoundError of an extra's module becomes the line."""
    import agents.cli.info as info

    def boom(args):
        import imageio  # noqa: F401  (blocked below)

    _block(monkeypatch, "imageio")
    monkeypatch.setattr(info, "run", boom)
    with pytest.raises(SystemExit) as exc:
        main(["info"])
    assert _one_line(exc) == 'vfl info: needs imageio, which is not installed: pip install "vfl-env[render]"'


def test_a_module_of_no_extra_keeps_its_traceback(monkeypatch):
    import agents.cli.info as info

    def boom(args):
        raise ModuleNotFoundError("No module named 'nothing_here'", name="nothing_here")

    monkeypatch.setattr(info, "run", boom)
    with pytest.raises(ModuleNotFoundError, match="nothing_here"):
        main(["info"])


def test_a_command_whose_parser_cannot_be_built_says_so_and_the_others_work(monkeypatch, capsys):
    import agents.cli.tune as tune

    def add_parser(sub):
        raise ModuleNotFoundError("No module named 'torch'", name="torch")

    monkeypatch.setattr(tune, "add_parser", add_parser)
    with pytest.raises(SystemExit) as exc:
        main(["tune", "--policy", "observer"])
    assert _one_line(exc) == 'vfl tune: needs torch, which is not installed: pip install "vfl-env[train]"'
    assert main(["info"]) == 0 and "vfl-env" in capsys.readouterr().out


def test_the_scripted_baselines_need_no_extra(monkeypatch):
    _block(monkeypatch, "stable_baselines3", "torch")
    extras.require_for_policies("evaluate", ["observer", "fl-tuned", "observer-tuned", "mine=./f.py:make",
                                             "pretrained_mine.py:make", "pretrained/mine.py:make"])
    from agents.policies.registry import make_policy
    from vfl_env.envs import FollowTheLeaderEnv

    policy = make_policy("observer-tuned", FollowTheLeaderEnv(sensing="pose"))
    assert callable(policy.predict)


def test_render_names_the_render_extra(monkeypatch, tmp_path):
    _block(monkeypatch, "imageio")
    with pytest.raises(SystemExit) as exc:
        main(["render", "--out", str(tmp_path / "a.png")])
    line = _one_line(exc)
    assert 'pip install "vfl-env[render]"' in line and ".gif" in line
