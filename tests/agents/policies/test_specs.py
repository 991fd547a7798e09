"""agents.policies.specs: spec parsing, user code from the current folder, the policy protocol check,
maneuver resolution; and make_policy / policy_env_keywords on top of them."""

from __future__ import annotations

import doctest
import sys
import uuid

import gymnasium as gym
import numpy as np
import pytest

import agents.policies.specs as specs
import vfl_env  # noqa: F401  (registers the ids)
from agents.benchmark.harness import resolve_maneuver as evaluate_resolve_maneuver
from agents.policies import make_policy, policy_env_keywords
from agents.policies.specs import CheckedPolicy, load_attribute, parse_spec, resolve_maneuver
from vfl_env import FollowTheLeaderVectorEnv

ENV_ID = "vfl_env/FollowTheLeader-v1"


def test_doctests():
    result = doctest.testmod(specs)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize("text, expected", [
    ("mine=./my_follower.py:make", ("mine", "./my_follower.py:make")),
    ("observer-tuned", ("observer-tuned", "observer-tuned")),
    ("ppo.v2=sb3:runs/ppo", ("ppo.v2", "sb3:runs/ppo")),
    ("sb3:runs/a=b", ("sb3:runs/a=b", "sb3:runs/a=b")),  # '=' inside a path is not an alias
    ("./dir=x/f.py:make", ("./dir=x/f.py:make", "./dir=x/f.py:make")),
])
def test_parse_spec(text, expected):
    assert tuple(parse_spec(text)) == expected


def test_parse_spec_refusals():
    with pytest.raises(ValueError, match="nothing after 'mine='"):
        parse_spec("mine=")
    with pytest.raises(ValueError, match="non-empty string"):
        parse_spec("  ")


def _module_name() -> str:
    return f"user_{uuid.uuid4().hex[:8]}"


def test_module_from_the_current_folder_without_sys_path(tmp_path, monkeypatch):
    name = _module_name()
    (tmp_path / f"{name}.py").write_text("def make(env):\n    return 'x'\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", ".", str(tmp_path))])
    assert load_attribute(f"{name}:make")(None) == "x"
    assert str(tmp_path) not in sys.path  # the folder is on sys.path only while importing


def test_missing_module_says_where_it_looked(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=rf"no module 'nomod_x' on sys.path or in the current folder "
                                         rf"{tmp_path} \(looked for nomod_x.py"):
        load_attribute("nomod_x:make")


def test_module_whose_own_import_fails_says_so(tmp_path, monkeypatch):
    name = _module_name()
    (tmp_path / f"{name}.py").write_text("import not_a_real_module_q\n")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=f"importing module '{name}' from .*No module named "
                                         "'not_a_real_module_q'"):
        load_attribute(f"{name}:make")


def test_file_errors(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "f.py").write_text("def make(env):\n    return None\n")
    with pytest.raises(ValueError, match=r"file './f.py' has no attribute 'mak' \(its callables: \['make'\]"):
        load_attribute("./f.py:mak")
    with pytest.raises(ValueError, match=r"no file './g.py' \(looked for .*g.py\)"):
        load_attribute("./g.py:make")
    (tmp_path / "bad.py").write_text("1/0\n")
    with pytest.raises(ValueError, match="importing './bad.py' failed: ZeroDivisionError"):
        load_attribute("./bad.py:make")
    with pytest.raises(ValueError, match="reserved|name saved models"):
        load_attribute("sb3:x:y")


def test_make_policy_from_a_file_with_an_alias(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.py").write_text(
        "import numpy as np\n"
        "def make(env):\n    return lambda obs: np.zeros((len(obs), 2))\n"  # a plain callable
        "def boom(env):\n    raise RuntimeError('no GPU here')\n"
        "def nothing(env):\n    return 3\n"
        "def single(env):\n"
        "    class P:\n"
        "        def predict(self, obs, state=None, episode_start=None, deterministic=True):\n"
        "            return np.zeros(2), state\n"
        "    return P()\n"
        "def bare(env):\n"
        "    class P:\n"
        "        def predict(self, obs, state=None, episode_start=None, deterministic=True):\n"
        "            return np.zeros((len(obs), 2))\n"
        "    return P()\n")
    venv = FollowTheLeaderVectorEnv(num_envs=5)
    obs, _ = venv.reset(seed=list(range(5)))
    policy = make_policy("mine=./p.py:make", venv)
    assert isinstance(policy, CheckedPolicy) and policy.name == "mine"
    assert policy.predict(obs)[0].shape == (5, 2)
    with pytest.raises(ValueError, match=r"policy spec './p.py:boom': boom\(env\) raised RuntimeError"):
        make_policy("./p.py:boom", venv)
    with pytest.raises(ValueError, match="policy 'z': the factory returned an int, which has no predict"):
        make_policy("z=./p.py:nothing", venv)
    with pytest.raises(ValueError, match=r"policy 'one' returned actions of shape \(2,\) for observations "
                                         r"of shape \(5, 5\); expected \(5, 2\)"):
        make_policy("one=./p.py:single", venv).predict(obs)


class _Echo:
    """Returns what it is told to, and records what it was handed."""

    def __init__(self, actions):
        self.actions, self.seen = actions, []

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.seen.append((np.shape(observation), None if episode_start is None else np.shape(episode_start)))
        return self.actions(observation), state


def test_checked_policy_batches_single_observations_and_clips():
    inner = _Echo(lambda obs: np.full((len(obs), 2), 3.0))
    policy = CheckedPolicy(inner, "echo")
    action, _ = policy.predict(np.zeros(5, np.float32), episode_start=True)
    assert inner.seen == [((1, 5), (1,))] and action.shape == (2,)
    assert np.all(action == 1.0)  # clipped as the envs clip


@pytest.mark.parametrize("actions, match", [
    (lambda obs: np.full((len(obs), 2), np.nan), r"non-finite actions \(NaN or inf\) in rows \[0, 1, 2\]"),
    (lambda obs: np.zeros((len(obs), 3)), r"actions of shape \(3, 3\) for observations of shape \(3, 5\)"),
    (lambda obs: "fast", "str 'fast', not numbers"),
])
def test_checked_policy_refusals(actions, match):
    with pytest.raises(ValueError, match=f"policy 'p' returned {match}"):
        CheckedPolicy(_Echo(actions), "p").predict(np.zeros((3, 5), np.float32))


def test_checked_policy_needs_predict():
    with pytest.raises(ValueError, match="policy 'q' .* has no predict"):
        CheckedPolicy(object(), "q")


def test_built_in_policies_are_checked_and_delegate():
    env = gym.make(ENV_ID, sensing="pose")
    policy = make_policy("fl=fl-speed", env)
    assert policy.name == "fl" and policy.feedforward == "speed"  # attributes are the policy's
    obs, _ = env.reset(seed=0)
    assert policy.predict(obs)[0].shape == (2,)


def test_env_keywords_of_a_factory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "k.py").write_text("def make(env):\n    pass\nmake.env_keywords = {'sensing': 'pose'}\n"
                                   "def bad(env):\n    pass\nbad.env_keywords = ['sensing']\n"
                                   "def noisy(env):\n    pass\nnoisy.env_keywords = {'noise_std': 5.0}\n")
    assert policy_env_keywords("mine=./k.py:make") == {"sensing": "pose"}
    assert policy_env_keywords("fl-full") == {"sensing": "pose", "leader_velocity": "known"}
    assert policy_env_keywords("observer") == {}
    with pytest.raises(ValueError, match="env_keywords must be a dict"):
        policy_env_keywords("./k.py:bad")
    with pytest.raises(ValueError, match=r"may set only the observation keywords \['sensing', "
                                         r"'leader_velocity'\], got \['noise_std'\]"):
        policy_env_keywords("./k.py:noisy")


def test_maneuvers(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    name = _module_name()
    (tmp_path / "m.py").write_text("def zig(t):\n    return 1.0, 0.2 if t % 4 < 2 else -0.2\n"
                                   "def broken(t):\n    return 1.0\n"
                                   "from vfl_env.sim.maneuvers import Circle\n"
                                   "class Slow(Circle):\n    pass\n")
    (tmp_path / f"{name}.py").write_text("def zag(t):\n    return 1.0, 0.0\n")
    assert evaluate_resolve_maneuver is resolve_maneuver
    label, fn = resolve_maneuver("./m.py:zig")
    assert label == "zig" and fn(1.0) == (1.0, 0.2)
    assert resolve_maneuver("z=./m.py:zig")[0] == "z"
    assert resolve_maneuver(f"{name}:zag")[0] == "zag"
    assert type(resolve_maneuver("./m.py:Slow")[1]).__name__ == "Slow"  # a subclass, built
    assert resolve_maneuver("paper") == ("paper", "paper")
    with pytest.raises(ValueError, match=r"maneuver './m.py:broken': maneuver callable must map t"):
        resolve_maneuver("./m.py:broken")
    with pytest.raises(ValueError, match="maneuver spec 'nomod_y:f': no module 'nomod_y'"):
        resolve_maneuver("nomod_y:f")
    with pytest.raises(ValueError, match="maneuver must be one of"):
        resolve_maneuver("zigzag")
