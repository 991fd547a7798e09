"""A plain ``pip install vfl-env`` (no extras): Gymnasium's ``check_env`` and PettingZoo's
``render_test`` over every render mode the envs list.  Run in a subprocess in which the packages
of the optional extras cannot be imported."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[2]
#: import names of the distributions the extras add
IMPORT_NAMES = {"pillow": "PIL", "pyyaml": "yaml", "stable-baselines3": "stable_baselines3"}


def _name(req: str) -> str:
    for sep in "<>=[; !~(":
        req = req.split(sep)[0]
    return req.strip().lower().replace("_", "-")


def _closure(names: set[str]) -> set[str]:
    """``names`` and everything they require (no extras), from the installed metadata."""
    from importlib import metadata

    seen, todo = set(), list(names)
    while todo:
        n = todo.pop()
        if n in seen:
            continue
        seen.add(n)
        try:
            reqs = metadata.requires(n) or []
        except metadata.PackageNotFoundError:
            continue
        todo += [_name(r) for r in reqs if "extra ==" not in r]
    return seen


def _extras_only() -> list[str]:
    """Import names of what the extras add on top of a plain install (core deps and their deps)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = _closure({_name(r) for r in project["dependencies"]})
    extras = {_name(r) for reqs in project["optional-dependencies"].values() for r in reqs}
    return sorted(IMPORT_NAMES.get(n, n.replace("-", "_")) for n in extras - core)


SCRIPT = """
import sys
for name in {blocked!r}:
    sys.modules[name] = None          # import of an extra's package fails, as without the extra
import gymnasium as gym
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import render_test
import vfl_env
from pettingzoo.utils.conversions import aec_wrapper_fn
from vfl_env.envs import FormationParallelEnv

check_env(gym.make("vfl_env/FollowTheLeader-v1").unwrapped)
render_test(aec_wrapper_fn(FormationParallelEnv))
print("plain install ok", gym.make("vfl_env/FollowTheLeader-v1").metadata["render_modes"])
"""


def test_check_env_and_render_test_without_the_extras():
    blocked = _extras_only()
    script = textwrap.dedent(SCRIPT.format(blocked=blocked))
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, env={"SDL_VIDEODRIVER": "dummy", "PYTHONPATH": str(ROOT),
                                            "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, f"blocked {blocked}:\n{done.stdout}\n{done.stderr[-3000:]}"
    assert "plain install ok" in done.stdout
