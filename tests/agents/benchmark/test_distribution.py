import numpy as np
import pytest

from agents.benchmark.distribution import (
    EXCLUSION_RADIUS,
    HELD_OUT_MANEUVERS,
    HELD_OUT_SLOTS,
    SEPARATION_RANGE,
    TRAIN_DTS,
    check_training,
    is_held_out_slot,
    sample_scenarios,
)


def test_scenarios_are_a_pure_function_of_the_seed():
    assert sample_scenarios(5, seed=3) == sample_scenarios(5, seed=3)
    assert sample_scenarios(5, seed=3) != sample_scenarios(5, seed=4)


def test_scenarios_never_touch_a_held_out_slot_and_stay_in_the_annulus():
    for s in sample_scenarios(400, seed=1):
        check_training(s.config())
        held = np.linalg.norm(np.asarray(HELD_OUT_SLOTS) - np.asarray(s.desired), axis=-1)
        assert held.min() >= EXCLUSION_RADIUS
        assert SEPARATION_RANGE[0] <= np.hypot(*s.desired) <= SEPARATION_RANGE[1]
        assert s.dt in TRAIN_DTS


@pytest.mark.parametrize("maneuver", HELD_OUT_MANEUVERS)
def test_check_training_refuses_held_out_maneuvers(maneuver):
    with pytest.raises(ValueError, match="held out"):
        check_training({"maneuver": maneuver, "desired": (2.9, 0.0)})


@pytest.mark.parametrize("slot", [*HELD_OUT_SLOTS, None, (1.6, 1.1)])
def test_check_training_refuses_held_out_slots(slot):
    assert slot is None or is_held_out_slot(slot)
    with pytest.raises(ValueError, match="held-out slot"):
        check_training({"maneuver": "random", "desired": slot})


#: sha256 of repr(sample_scenarios(16, seed=s) for s in (0, 1, 7, 1_000_003)) as drawn before maneuver
#: mixes existed: the shipped pretrained model and the tune results were drawn from exactly these
DEFAULT_DRAW_SHA256 = "2772771546dc862408b8bb6bbc681424f55e228672f6c18149d6dba57f8d6987"


@pytest.mark.parametrize("mix", [{}, {"maneuvers": None}, {"maneuvers": ["random"]},
                                 {"maneuvers": ("random",), "weights": [3]}])
def test_the_default_draw_is_unchanged(mix):
    import hashlib

    draws = [sample_scenarios(16, seed=s, **mix) for s in (0, 1, 7, 1_000_003)]
    assert hashlib.sha256(repr(draws).encode()).hexdigest() == DEFAULT_DRAW_SHA256


def test_a_maneuver_mix_draws_leaders_by_weight_and_keeps_everything_else():
    from vfl_env.sim.maneuvers import RandomManeuver

    def zigzag(t):
        return 0.8, 0.3

    default = sample_scenarios(600, seed=5)
    mixed = sample_scenarios(600, seed=5, maneuvers=["random", "circle", zigzag], weights=[2, 1, 1])
    kinds = [m.maneuver if not isinstance(m.maneuver, RandomManeuver) else "random" for m in mixed]
    share = {k: sum(x is k or x == k for x in kinds) / len(kinds) for k in ("random", "circle", zigzag)}
    assert share["random"] == pytest.approx(0.5, abs=0.06)
    assert share["circle"] == pytest.approx(0.25, abs=0.06) and share[zigzag] == pytest.approx(0.25, abs=0.06)
    for d, m in zip(default, mixed):  # the slot, period, noise and dropout of the seed stay
        assert (d.desired, d.dt, d.noise_std, d.dropout) == (m.desired, m.dt, m.noise_std, m.dropout)
        assert not isinstance(m.maneuver, RandomManeuver) or m.maneuver == d.maneuver
    assert sample_scenarios(50, seed=5, maneuvers=["random", "circle"]) == sample_scenarios(
        50, seed=5, maneuvers=["random", "circle"], weights=[7, 7])


@pytest.mark.parametrize("maneuvers, weights, message", [
    (["random", "weave"], None, "maneuver 'weave' is held out: training and tuning may not use it"),
    ([], None, "maneuvers must be a non-empty list"),
    ("random", None, "maneuvers must be a non-empty list"),
    (["circle", "circle"], None, "maneuvers must be distinct"),
    (["random", "circle"], [1], r"weights must be one per maneuver \(2\), got 1"),
    (["random", "circle"], [1, 0], "weights must be positive finite numbers, got 0"),
    (["random", "circle"], [1, float("inf")], "positive finite numbers, got inf"),
    (["random", "circle"], [1, True], "positive finite numbers, got True"),
    (["random", "circle"], "1 2", "weights must be a list of numbers"),
])
def test_bad_maneuver_mixes_are_refused(maneuvers, weights, message):
    from agents.benchmark.distribution import check_mix

    with pytest.raises(ValueError, match=message):
        check_mix(maneuvers, weights)
    with pytest.raises(ValueError, match=message):
        sample_scenarios(2, maneuvers=maneuvers, weights=weights)
