import numpy as np
import pytest

from vfl_env.sim.kinematics import unicycle_step
from vfl_env.sim.maneuvers import MANEUVERS, FigureEight, RandomManeuver, make_maneuver


def test_paper_maneuver_turns_on_10_to_15_seconds():
    m = make_maneuver("paper")
    t = np.array([0.0, 9.99, 10.0, 14.99, 15.0, 29.9])
    v, w = m.velocity(t, np.zeros((6, 0)))
    assert np.allclose(v, 1.0)
    assert np.allclose(w, [0, 0, 0.3, 0.3, 0, 0])
    assert m.nominal_speed == 1.0


@pytest.mark.parametrize("name", sorted(MANEUVERS))
def test_every_named_maneuver_is_finite_and_batched(name):
    m = make_maneuver(name)
    rng = np.random.default_rng(0)
    params = np.stack([m.sample(rng) for _ in range(4)])
    t = np.linspace(0, 30, 4)
    v, w = m.velocity(t, params)
    assert v.shape == w.shape == (4,)
    assert np.all(np.isfinite(v)) and np.all(np.isfinite(w))


def test_figure_eight_closes_after_two_loops():
    m = FigureEight(speed=1.0, radius=2.0)
    dt, pose = 0.01, np.zeros(3)
    steps = round(2 * 2 * np.pi * 2.0 / dt)
    for k in range(steps):
        v, w = m.velocity(np.array([k * dt]), np.zeros((1, 0)))
        pose = unicycle_step(pose, v[0], w[0], dt)
    assert np.linalg.norm(pose[:2]) < 0.05


def test_random_maneuver_is_seeded_smooth_and_bounded():
    m = RandomManeuver()
    a = m.sample(np.random.default_rng(7))
    b = m.sample(np.random.default_rng(7))
    assert np.array_equal(a, b)
    t = np.arange(0, 60, 0.01)
    params = np.broadcast_to(a, (t.size, a.size))
    v, w = m.velocity(t, params)
    lo, hi = m.speed_range
    assert v.min() >= lo - 1e-9 and v.max() <= hi + 1e-9
    assert np.abs(w).max() <= m.max_turn_rate + 1e-9
    accel = np.abs(np.diff(v)) / 0.01
    assert accel.max() <= 2 * np.pi * m.max_frequency * (hi - lo) / 2 + 1e-6


def test_callable_maneuver():
    m = make_maneuver(lambda t: (1.0 + 0.1 * t, 0.0))
    v, w = m.velocity(np.array([0.0, 1.0]), np.zeros((2, 0)))
    assert np.allclose(v, [1.0, 1.1]) and m.nominal_speed == 1.0


@pytest.mark.parametrize("bad", ["zigzag", 3, None])
def test_unknown_maneuver_is_refused(bad):
    with pytest.raises(ValueError, match="maneuver"):
        make_maneuver(bad)


def test_callable_that_fails_is_refused():
    with pytest.raises(ValueError, match="maneuver callable"):
        make_maneuver(lambda t: "nope")


def test_the_kernels_named_offsets_match_its_field_table_and_every_maneuver_packs_by_it():
    """kernel.MANEUVER_FIELDS names each kind's constants in static[M_BASE:]; the offsets leader_command
    reads (<KIND>_<FIELD>) point at those fields, and kernel_constants packs them in that order."""
    from vfl_env.sim import kernel

    prefix = {kernel.K_PAPER: "PAPER", kernel.K_STRAIGHT: "STRAIGHT", kernel.K_CIRCLE: "CIRCLE",
              kernel.K_WEAVE: "WEAVE", kernel.K_FIGURE_EIGHT: "EIGHT", kernel.K_STOP_AND_GO: "STOP",
              kernel.K_RANDOM: "RANDOM"}
    short = {"n_modes": "MODES"}
    for kind, fields in kernel.MANEUVER_FIELDS.items():
        for j, name in enumerate(fields):
            assert getattr(kernel, f"{prefix[kind]}_{short.get(name, name.upper())}") == kernel.M_BASE + j
    for cls in MANEUVERS.values():
        m = cls()
        fields = kernel.MANEUVER_FIELDS[m.kernel_kind]
        assert m.kernel_constants() == tuple(float(getattr(m, f)) for f in fields)
