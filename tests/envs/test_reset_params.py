"""The reset option ``params``: the maneuver's per-episode parameters instead of the episode's draw.

Every env kind takes it; it replaces only the maneuver's draw (the start offsets and the noise stay
the seed's), per row in the batched envs, and a bad value changes nothing.
"""

from __future__ import annotations

import numpy as np
import pytest

from vfl_env import FollowTheLeaderEnv, FollowTheLeaderVectorEnv, FormationVectorEnv, formation_v1

STEPS = 25
ACTION = np.array([0.4, -0.1])


def _drawn(seed: int, **config) -> np.ndarray:
    """The maneuver parameters episode 0 of ``seed`` draws."""
    env = FollowTheLeaderEnv(**config)
    env.reset(seed=seed)
    return env.world.params[0].copy()


def _single_run(seed: int, options=None, **config) -> list[tuple]:
    env = FollowTheLeaderEnv(**config)
    obs, info = env.reset(seed=seed, options=options)
    out = [(obs, info["leader_velocity"], info["relative_state"])]
    for _ in range(STEPS):
        obs, reward, term, trunc, info = env.step(ACTION)
        out.append((obs, info["leader_velocity"], info["relative_state"], reward))
    return out


def test_single_env_params_replace_only_the_maneuver_draw():
    p0 = _drawn(0, maneuver="random", noise_std=2.0)
    assert p0.shape == (19,)
    given = _single_run(1, {"params": p0}, maneuver="random", noise_std=2.0)
    own = _single_run(1, maneuver="random", noise_std=2.0)
    other = _single_run(0, maneuver="random", noise_std=2.0)
    # the start is seed 1's, the leader drives seed 0's path
    assert np.array_equal(given[0][2], own[0][2]) and not np.array_equal(given[0][2], other[0][2])
    for g, o in zip(given[1:], other[1:]):
        assert np.array_equal(g[1], o[1])
    # a given draw is the drawn one, bit for bit: seed 0 with its own parameters is seed 0
    again = _single_run(0, {"params": p0}, maneuver="random", noise_std=2.0)
    for a, o in zip(again, other):
        for x, y in zip(a, o):
            assert np.array_equal(x, y)


def test_vector_env_rows_with_their_own_params_equal_single_envs():
    params = np.stack([_drawn(s, maneuver="random") for s in (10, 11, 12)])
    seeds = [3, 4, 5]
    env = FollowTheLeaderVectorEnv(num_envs=3, maneuver="random", noise_std=1.0)
    obs, info = env.reset(seed=seeds, options={"params": params})
    runs = [_single_run(s, {"params": p}, maneuver="random", noise_std=1.0) for s, p in zip(seeds, params)]
    assert np.array_equal(obs, np.stack([r[0][0] for r in runs]))
    for k in range(STEPS):
        obs, reward, *_, info = env.step(np.tile(ACTION, (3, 1)))
        assert np.array_equal(obs, np.stack([r[k + 1][0] for r in runs]))
        assert np.array_equal(info["leader_velocity"], np.stack([r[k + 1][1] for r in runs]))
        assert np.array_equal(reward, np.array([r[k + 1][3] for r in runs]))


def test_vector_env_partial_reset_takes_one_row_per_env_reset():
    params = np.stack([_drawn(s, maneuver="random") for s in (20, 21)])
    env = FollowTheLeaderVectorEnv(num_envs=3, maneuver="random")
    env.reset(seed=0)
    before = env.world.params[1].copy()
    env.reset(options={"params": params, "reset_mask": np.array([True, False, True])})
    assert np.array_equal(env.world.params[[0, 2]], params)
    assert np.array_equal(env.world.params[1], before)


def test_formation_envs_take_params():
    p = _drawn(7, maneuver="random")
    par = formation_v1.parallel_env(n_followers=2, maneuver="random")
    par.reset(seed=3, options={"params": p})
    vec = FormationVectorEnv(num_envs=2, n_followers=2, maneuver="random")
    vec.reset(seed=3, options={"params": np.stack([p, _drawn(8, maneuver="random")])})
    assert np.array_equal(vec.world.params[0], p) and np.array_equal(par.world.params[0], p)
    act = {a: ACTION for a in par.agents}
    for _ in range(STEPS):
        _, _, _, _, infos = par.step(act)
        obs, _, _, _, info = vec.step(np.tile(ACTION, (2, 2, 1)))
        for i, a in enumerate(par.possible_agents):  # copy 0 is the parallel env (seed 3)
            assert np.array_equal(info["relative_state"][0, i], infos[a]["relative_state"])
    leader = np.stack([_single_run(8, {"params": vec.world.params[1]}, maneuver="random")[k][1]
                       for k in range(STEPS + 1)])
    assert np.array_equal(info["leader_velocity"][1, 0], leader[-1])


@pytest.mark.parametrize("bad", [np.ones(18), np.r_[np.inf, np.ones(18)], "abc", np.ones((2, 19)),
                                 np.ones(19) + 1j])
def test_bad_params_raise_and_change_nothing(bad):
    env = FollowTheLeaderEnv(maneuver="random")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"options\['params'\]"):
        env.reset(options={"params": bad})
    obs, info = env.reset()  # episode 1 of seed 0, as if the bad reset had not been asked
    ref = FollowTheLeaderEnv(maneuver="random")
    ref.reset(seed=0)
    ref_obs, ref_info = ref.reset()
    assert np.array_equal(obs, ref_obs) and np.array_equal(env.world.params, ref.world.params)


def test_params_for_a_maneuver_without_any():
    env = FollowTheLeaderEnv()  # paper: no per-episode parameters
    env.reset(seed=0, options={"params": np.zeros(0)})  # the empty row is the draw
    with pytest.raises(ValueError, match="takes none"):
        env.reset(options={"params": (0.3,)})
