import numpy as np
import pytest

from vfl_env.sim.formation import default_slots, resolve_parents, subtree, topological_order


def test_chain_and_wedge():
    assert resolve_parents("chain", 4) == (-1, 0, 1, 2)
    assert resolve_parents("wedge", 3) == (-1, -1, -1)
    assert resolve_parents([-1, 0, 0], 3) == (-1, 0, 0)


@pytest.mark.parametrize(
    "parents, n, match",
    [([1, 0], 2, "cycle"), ([0], 1, "formation\\[0\\]"), ([-1, 5], 2, "formation\\[1\\]"),
     ([-1], 2, "entries"), ("ring", 2, "formation must be"), ([-1, 2, 1], 3, "cycle")],
)
def test_bad_parent_lists(parents, n, match):
    with pytest.raises(ValueError, match=match):
        resolve_parents(parents, n)


def test_n_followers_must_be_positive():
    with pytest.raises(ValueError, match="n_followers"):
        resolve_parents("chain", 0)


def test_topological_order_puts_parents_first():
    parents = (2, -1, 1, 0)
    order = topological_order(parents)
    assert sorted(order) == [0, 1, 2, 3]
    for i in order:
        if parents[i] >= 0:
            assert order.index(parents[i]) < order.index(i)
    assert subtree(parents, 2) == {2, 0, 3}


def test_default_slots_echelon_and_v():
    assert np.allclose(default_slots((-1, 0, 1)), [[1.5, 1.0]] * 3)
    assert np.allclose(default_slots((-1, -1, -1, -1)), [[1.5, 1], [1.5, -1], [3, 2], [3, -2]])


@pytest.mark.parametrize("parents", [[-1, 0.5], [-1, True], [-1, "0"]])
def test_parent_lists_must_hold_integers(parents):
    with pytest.raises(ValueError, match="integers"):
        resolve_parents(parents, 2)


def test_long_chains_and_deep_trees_resolve():
    # a 4000-follower chain: the cycle check, the order and the subtree walk the tree once each
    n = 4000
    parents = resolve_parents("chain", n)
    assert topological_order(parents) == tuple(range(n))
    assert subtree(parents, n - 10) == set(range(n - 10, n))
    assert default_slots(parents).shape == (n, 2)
    with pytest.raises(ValueError, match="cycle"):
        resolve_parents([n - 1] + list(range(n - 1)), n)  # a ring through every follower
    deep = [-1] + [i - 1 for i in range(1, n)]  # the same chain as an explicit list
    assert resolve_parents(deep, n) == parents


def test_default_wedge_fits_inside_r_max_for_any_n_or_says_how_many_fit():
    for n in range(1, 15):
        sep = np.linalg.norm(default_slots((-1,) * n, r_min=0.5, r_max=4.0), axis=-1)
        assert sep.max() < 4.0 and sep.min() > 0.5
    # up to 4 behind one robot the slots are the uncompressed echelon / V
    assert np.allclose(default_slots((-1,) * 4, r_min=0.5, r_max=4.0), default_slots((-1,) * 4))
    with pytest.raises(ValueError, match=r"n_followers=15: .*at most 14 .*desired="):
        default_slots((-1,) * 15, r_min=0.5, r_max=4.0)


def _slots_as_before(parents, base=(1.5, 1.0), r_max=None):
    """default_slots as it was written before it went linear (parents.count per parent: O(N^2))."""
    parents = tuple(parents)
    length = float(np.hypot(*base))
    per = {p: (parents.count(p) + 1) // 2 for p in set(parents)}
    scale = dict.fromkeys(per, 1.0)
    if r_max is not None:
        for p, ranks in per.items():
            if length * ranks >= r_max:
                scale[p] = 0.9 * r_max / (length * ranks)
    slots, count = np.zeros((len(parents), 2)), {}
    for i, p in enumerate(parents):
        k = count.get(p, 0)
        count[p] = k + 1
        rank = (k // 2 + 1) * scale[p]
        slots[i] = (base[0] * rank, base[1] * rank * (1 if k % 2 == 0 else -1))
    return slots


def test_default_slots_are_the_same_as_before_for_small_formations():
    rng = np.random.default_rng(0)
    for n in (1, 2, 5, 17, 120):
        for parents in (tuple(range(-1, n - 1)), (-1,) * n,
                        tuple(int(rng.integers(-1, i)) if i else -1 for i in range(n))):
            for r_max in (None, 4.0, 40.0):
                np.testing.assert_array_equal(default_slots(parents, r_max=r_max),
                                              _slots_as_before(parents, r_max=r_max))


def test_a_200k_formation_builds_in_linear_time():
    """200k followers: default_slots and the parent checks are linear (the quadratic count took > 600 s
    here, past the test timeout); a binary tree of 200k, each robot with two children at +-x2."""
    from vfl_env.sim.config import make_config

    n = 200_000
    tree = tuple((i - 1) // 2 if i else -1 for i in range(n))
    slots = default_slots(tree, r_max=4.0)
    assert slots.shape == (n, 2)
    np.testing.assert_array_equal(slots[1::2], np.tile([1.5, 1.0], (len(slots[1::2]), 1)))
    np.testing.assert_array_equal(slots[2::2], np.tile([1.5, -1.0], (len(slots[2::2]), 1)))
    config = make_config(n_followers=n, formation=list(tree))
    np.testing.assert_array_equal(config.slots, slots)
    assert config.parents == tree
