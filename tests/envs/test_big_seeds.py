"""Seeds past 64 bits are never wrapped: ``reset(seed=2**64)`` is not seed 0's episode in any env kind
(vfl_env.sim.noise.stream_seed hashes the whole integer), and every seed below 2**64 keeps its v1 stream."""

import numpy as np
import pytest

from vfl_env import FollowTheLeaderEnv, FollowTheLeaderVectorEnv, FormationVectorEnv, formation_v1
from vfl_env.sim.noise import seed_key, stream_seed

BIG = [2**64, 2**64 + 1, 2**65, 2**128 + 5, 18446744073709551616 * 3]


def test_stream_seed_keeps_64_bit_seeds_and_hashes_bigger_ones_apart():
    for s in (0, 1, 2**63 - 1, 2**63, 2**64 - 1):
        assert stream_seed(s) == s
    folded = [stream_seed(s) for s in BIG]
    assert len(set(folded)) == len(BIG) and all(0 <= f < 2**64 for f in folded)
    assert all(f not in (0, 1, 2, 3, 5) for f in folded)  # not the low bits (2**64 -> 0, 2**64 + 1 -> 1, ...)
    assert stream_seed(2**64) == stream_seed(2**64)  # a pure function
    assert int(seed_key(stream_seed(2**64))) != int(seed_key(0))


def _single(seed):
    env = FollowTheLeaderEnv(maneuver="random")
    obs, info = env.reset(seed=seed)
    return np.concatenate([obs, info["relative_state"]])


def _parallel(seed):
    env = formation_v1.parallel_env(n_followers=2, maneuver="random")
    obs, infos = env.reset(seed=seed)
    return np.concatenate([obs["follower_0"], infos["follower_1"]["relative_state"]])


def _vector(seed):
    env = FollowTheLeaderVectorEnv(num_envs=2, maneuver="random")
    obs, info = env.reset(seed=seed)
    return np.concatenate([obs.ravel(), info["relative_state"].ravel()])


def _formvec(seed):
    env = FormationVectorEnv(num_envs=2, n_followers=2, maneuver="random")
    obs, info = env.reset(seed=seed)
    return np.concatenate([obs.ravel(), info["relative_state"].ravel()])


@pytest.mark.parametrize("first", [_single, _parallel, _vector, _formvec], ids=lambda f: f.__name__[1:])
def test_a_seed_past_64_bits_is_not_its_low_bits(first):
    assert not np.array_equal(first(2**64), first(0))
    assert not np.array_equal(first(2**64 + 1), first(1))
    assert np.array_equal(first(2**64), first(2**64))  # still reproducible
    assert np.array_equal(first(2**64 - 1), first(2**64 - 1))


def test_vector_rows_past_64_bits_equal_single_envs_seeded_alike():
    """Row i of a vector env reset with seed s is a single env reset with s + i, across 2**64."""
    env = FollowTheLeaderVectorEnv(num_envs=2, maneuver="random")
    obs, _ = env.reset(seed=2**64 - 1)
    for i in range(2):
        single, _ = FollowTheLeaderEnv(maneuver="random").reset(seed=2**64 - 1 + i)
        assert np.array_equal(obs[i], single)
    assert not np.array_equal(obs[1], FollowTheLeaderEnv(maneuver="random").reset(seed=0)[0])
