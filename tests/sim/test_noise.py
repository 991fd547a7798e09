import numpy as np

from vfl_env.sim.noise import normal, uniform


def test_counter_noise_is_a_pure_function_of_key_and_counter():
    keys = np.array([11, 12], dtype=np.uint64)
    a = normal(keys[:, None], np.arange(1000)[None, :])
    b = normal(keys[1:, None], np.arange(1000)[None, :])
    assert np.array_equal(a[1:], b)  # the batch does not change a row's numbers
    assert abs(np.corrcoef(a)[0, 1]) < 0.1


def test_distribution():
    z = normal(np.uint64(5), np.arange(200000))
    assert abs(z.mean()) < 0.01 and abs(z.std() - 1) < 0.01
    u = uniform(np.uint64(5), np.arange(200000))
    assert 0 < u.min() and u.max() < 1 and abs(u.mean() - 0.5) < 0.005
