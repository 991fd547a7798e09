import numpy as np

from vfl_env.sim.noise import hash64, normal_pair, seed_key, uniform, uniform_pair


def test_counter_noise_is_a_pure_function_of_key_and_counter():
    keys = np.array([11, 12], dtype=np.uint64)
    a = normal_pair(keys[:, None], np.arange(1000)[None, :])
    b = normal_pair(keys[1:, None], np.arange(1000)[None, :])
    assert np.array_equal(a[1:], b)  # the batch does not change a row's numbers
    assert abs(np.corrcoef(a[..., 0])[0, 1]) < 0.1


def test_distribution():
    z = normal_pair(np.uint64(5), np.arange(100000))
    for part in (z[..., 0], z[..., 1], z.ravel()):
        assert abs(part.mean()) < 0.01 and abs(part.std() - 1) < 0.01
    assert abs(np.corrcoef(z[:, 0], z[:, 1])[0, 1]) < 0.01  # the two Box-Muller outputs are independent
    u = uniform(np.uint64(5), np.arange(200000))
    assert 0 < u.min() and u.max() < 1 and abs(u.mean() - 0.5) < 0.005
    pair = uniform_pair(np.uint64(5), np.arange(200000))
    assert 0 < pair.min() and pair.max() < 1 and np.allclose(pair.mean(axis=0), 0.5, atol=0.005)
    assert abs(np.corrcoef(pair[:, 0], pair[:, 1])[0, 1]) < 0.01


def test_seed_keys_differ_and_hashes_depend_on_key_and_counter():
    keys = seed_key(np.arange(1000))
    assert np.unique(keys).size == 1000
    h = hash64(keys[:, None], np.arange(3)[None, :])  # episode e of seed s, as a vector env draws them
    assert np.unique(h).size == h.size  # (seed 0, episode 1) is not (seed 1, episode 0)
