import numpy as np
import pytest

from agents.distribution import (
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
