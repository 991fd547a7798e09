"""User code failing mid-run (agents/common/rollout.py): a policy whose predict raises, a maneuver that
raises, returns a string or a leader speed past the bound, a factory that raises; each one error
naming the policy or maneuver, the scenario, the seed and the time, the original exception chained;
VFL_DEBUG=1 prints its traceback."""

import numpy as np
import pytest

from agents.cli import main as cli
from agents.common.rollout import Group, rollout


class Flaky:
    """Raises on its 3rd predict."""

    name = "flaky"

    def __init__(self):
        self.calls = 0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        if self.calls == 3:
            raise RuntimeError("boom at 3")
        return np.zeros((len(obs), 2)), state


class Still:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(obs), 2)), state


def late(t):
    if t > 0.2:
        raise ZeroDivisionError("late maneuver")
    return 0.5, 0.0


def fast(t):
    return ("fast", 0.0) if t > 0.2 else (0.5, 0.0)


def huge(t):
    return (1e9, 0.0) if t > 0.2 else (0.5, 0.0)


def test_a_policy_that_raises_mid_run_is_named_with_scenario_seed_and_time():
    with pytest.raises(ValueError) as info:
        rollout(Flaky(), [Group({"maneuver": "paper", "max_steps": 20}, seeds=[4, 5])])
    message = str(info.value)
    assert message.startswith("policy 'flaky' failed in its predict for step 3 (t = 0.1 s) of "
                              "maneuver Paper(")
    assert "slot (1.5, 1.0), noise_std 0 px, seeds 4, 5: RuntimeError: boom at 3" in message
    assert isinstance(info.value.__cause__, RuntimeError)


@pytest.mark.parametrize("maneuver, message", [
    (late, r" failed: ZeroDivisionError: late maneuver$"),
    (fast, r" failed: ValueError: could not convert string to float: 'fast'$"),
    (huge, r": the maneuver gave the leader \(v, w\) = \(1e\+09, 0\); a maneuver's \|v\| \(m/s\) and \|w\| "
           r"\(rad/s\) must be at most 1e\+06$"),
])
def test_a_maneuver_that_fails_mid_run_is_named_with_scenario_seed_and_time(maneuver, message):
    with pytest.raises(ValueError, match=r"^step \d+ \(t = 0\.\d+ s to 0\.\d+ s\) of maneuver "
                                         rf"FunctionManeuver\('{maneuver.__name__}'\), slot \(1.5, 1.0\), "
                                         rf"noise_std 0 px, seed 7 \(mine\)" + message):
        rollout(Still(), [Group({"maneuver": maneuver, "max_steps": 20}, seeds=[7], label="mine")])


def test_a_policy_factory_that_raises_is_named():
    def factory(env):
        raise KeyError("no such weights")

    with pytest.raises(ValueError, match=r"^the policy factory .*factory raised KeyError: 'no such weights' "
                                         r"building the policy for maneuver Paper\("):
        rollout(factory, [Group({"maneuver": "paper", "max_steps": 5}, seeds=[0])])


@pytest.fixture(name="user_file")
def _user_file(tmp_path, monkeypatch):
    (tmp_path / "mine.py").write_text(
        "import numpy as np\n"
        "class Bad:\n"
        "    def __init__(self):\n"
        "        self.calls = 0\n"
        "    def predict(self, obs, state=None, episode_start=None, deterministic=True):\n"
        "        self.calls += 1\n"
        "        if self.calls == 5:\n"
        "            raise RuntimeError('boom at 5')\n"
        "        return np.zeros((len(obs), 2)), state\n"
        "def make(env):\n"
        "    return Bad()\n"
        "def late(t):\n"
        "    if t > 0.5:\n"
        "        raise ZeroDivisionError('late maneuver')\n"
        "    return 0.5, 0.0\n")
    monkeypatch.chdir(tmp_path)


def test_vfl_evaluate_names_a_failing_policy_in_one_line(user_file, capsys, monkeypatch):
    argv = ["evaluate", "--policies", "./mine.py:make", "--maneuvers", "paper", "--seeds", "1",
            "--max-steps", "20", "--no-progress-bar", "--workers", "1"]
    with pytest.raises(SystemExit, match=r"^vfl evaluate: policy './mine.py:make' failed in its predict for "
                                         r"step 5 \(t = 0.2 s\) of maneuver Paper\(.*seed 0.*: RuntimeError: "
                                         r"boom at 5$") as info:
        cli(argv)
    assert "\n" not in str(info.value)
    assert "Traceback" not in capsys.readouterr().err
    monkeypatch.setenv("VFL_DEBUG", "1")
    with pytest.raises(SystemExit):
        cli(argv)
    err = capsys.readouterr().err
    assert "Traceback" in err and "RuntimeError: boom at 5" in err


def test_vfl_evaluate_names_a_failing_maneuver_in_one_line(user_file):
    with pytest.raises(SystemExit, match=r"^vfl evaluate: step 11 \(t = 0.5 s to 0.55 s\) of maneuver "
                                         r"FunctionManeuver\('late'\), slot .*seed 0 failed: "
                                         r"ZeroDivisionError: late maneuver$"):
        cli(["evaluate", "--policies", "fl-speed", "--maneuvers", "./mine.py:late", "--seeds", "1",
             "--max-steps", "20", "--no-progress-bar", "--workers", "1", "--noise", "0"])
