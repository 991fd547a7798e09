"""The docs site's env pages (docs/envs/*.md) are what agents.tools.env_pages makes from the envs now."""

from pathlib import Path

import gymnasium as gym
import pytest

import vfl_env
from agents.tools import env_pages
from vfl_env.sim.config import make_config
from vfl_env.sim.world import observation_names

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module", name="pages")
def pages_fixture():
    return env_pages.pages()


def test_committed_env_pages_equal_what_the_envs_give_now(pages):
    assert sorted(pages) == [f"docs/envs/{k.stem}.md" for k in sorted(env_pages.KINDS, key=lambda k: k.stem)]
    for rel, text in pages.items():
        path = ROOT / rel
        assert path.is_file(), f"{rel} is missing: run `make docs-envs`"
        assert path.read_text() == text, f"{rel} differs from what the envs give now: run `make docs-envs`"


def test_the_pages_hold_the_envs_spaces_and_entries(pages):
    single = pages["docs/envs/single.md"]
    env = gym.make("vfl_env/FollowTheLeader-v1")
    shape = env.observation_space.shape
    assert f"| Observation space | `Box(low, high per entry, {shape}, float32)` |" in single
    assert "| Action space | `Box(-1, 1, (2,), float32)` |" in single
    names = ", ".join(f"`{n}`" for n in env.unwrapped.observation_names)
    assert f"| `pose` | `hidden` | {shape} | {names} |" in single
    known = observation_names(make_config(sensing="panoramic", leader_velocity="known"))
    assert f"| ({len(known)},) | {', '.join(f'`{n}`' for n in known)} |" in single
    fvec = pages["docs/envs/formation_vector.md"]
    assert "| Observation space | `Box(low, high per entry, (8, 3, 5), float32)` |" in fvec
    assert "| Reward | ndarray (8, 3) float64 |" in fvec
    for code in vfl_env.EndReason:
        assert f"| {int(code)} | `{code.name}` |" in fvec
    assert "| `num_envs` |" in fvec and "| `render_agent` |" in fvec
    assert "| `latency_steps` | `0` |" in pages["docs/envs/parallel.md"]


def test_an_entry_the_tables_do_not_describe_is_an_error(monkeypatch):
    entries = dict(env_pages.OBSERVATION_ENTRIES)
    del entries["phi"]
    monkeypatch.setattr(env_pages, "OBSERVATION_ENTRIES", entries)
    with pytest.raises(ValueError, match="observation entry 'phi' has no meaning and unit"):
        env_pages.page(env_pages.KINDS[0])


def test_a_constructor_argument_the_tables_do_not_describe_is_an_error(monkeypatch):
    arguments = dict(env_pages.ARGUMENTS)
    del arguments["autoreset_mode"]
    monkeypatch.setattr(env_pages, "ARGUMENTS", arguments)
    with pytest.raises(ValueError, match=r"takes \['autoreset_mode'\]"):
        env_pages.page(env_pages.KINDS[1])


def test_check_names_a_stale_page(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(env_pages, "_ROOT", tmp_path)
    assert env_pages.main(["--check"]) == 1
    err = capsys.readouterr().err
    assert "docs/envs/single.md differs from what the envs give now: run `make docs-envs`" in err
    env_pages.write_pages(tmp_path)
    assert env_pages.main(["--check"]) == 0
