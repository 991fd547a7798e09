"""The training distribution's reality-gap draws (domain randomisation; issue 19): off by default, within
their ranges when on, the rest of a seed's draw unchanged, bad ranges refused."""

import math

import pytest

from agents.benchmark.distribution import (
    GAP_RANGE_KEYWORDS,
    GAP_RANGES,
    check_gap,
    check_training,
    sample_scenarios,
)
from vfl_env import make_config


def _has_gap() -> bool:
    try:
        make_config(latency_steps=1)
    except TypeError:
        return False
    return True


needs_gap = pytest.mark.skipif(not _has_gap(), reason="the reality-gap env keywords (latency_steps, ...) are "
                               "not in vfl_env yet: vfl_env.make_config(latency_steps=1) raises TypeError")


def test_no_gap_is_the_default_draw():
    assert check_gap(None) == {} and check_gap({}) == {}
    default = sample_scenarios(20, seed=4)
    assert sample_scenarios(20, seed=4, gap={}) == default == sample_scenarios(20, seed=4, gap=None)
    assert all(s.gap == () and "latency_steps" not in s.config() for s in default)


@pytest.mark.parametrize("gap, message", [
    ([("latency_steps", (0, 4))], r"gap must be a dict of reality-gap keyword -> \(low, high\), got \["),
    ({"noise_std": (0, 1)}, r"gap keyword 'noise_std' is not one the distribution draws; allowed: latency_"),
    ({"latency_steps": (0, 1.5)}, r"gap latency_steps must be a range \(low, high\) of finite integers with "
                                  r"0 <= low <= high, got \(0, 1.5\)"),
    ({"latency_steps": (3, 1)}, r"gap latency_steps must be a range .* got \(3, 1\)"),
    ({"actuator_tau": (-0.1, 0.3)}, r"gap actuator_tau must be a range \(low, high\) of finite numbers with "
                                    r"0 <= low <= high, got \(-0.1, 0.3\)"),
    ({"slip_std": (0, math.nan)}, r"gap slip_std must be a range .* got \(0, nan\)"),
    ({"slip_std": (0, 0.1, 0.2)}, r"gap slip_std must be a range .* got \(0, 0.1, 0.2\)"),
    ({"slip_std": 0.1}, r"gap slip_std must be a range .* got 0.1"),
    ({"calibration_error": (False, 0.1)}, r"gap calibration_error must be a range .* got \(False, 0.1\)"),
])
def test_bad_gap_ranges_are_refused(gap, message):
    with pytest.raises(ValueError, match=message):
        check_gap(gap)
    with pytest.raises(ValueError, match=message):
        sample_scenarios(2, gap=gap)


@needs_gap
def test_an_end_the_env_refuses_gets_the_envs_message():
    with pytest.raises(ValueError, match=r"gap calibration_error range \(0, 1\): calibration_error must be"):
        check_gap({"calibration_error": (0, 1)})


@needs_gap
def test_gap_draws_stay_within_their_ranges_and_keep_the_rest_of_the_draw():
    gap = {**GAP_RANGES, "latency_jitter": (0, 1), "accel_max": (0.0, 2.0)}
    assert set(gap) == set(GAP_RANGE_KEYWORDS)
    drawn = sample_scenarios(300, seed=2, gap=gap)
    assert drawn == sample_scenarios(300, seed=2, gap=gap)  # a pure function of the seed
    for d, s in zip(sample_scenarios(300, seed=2), drawn):
        keep = ("maneuver", "desired", "dt", "noise_std", "dropout")
        assert [getattr(d, k) for k in keep] == [getattr(s, k) for k in keep]
        values = dict(s.gap)
        assert list(values) == list(gap)
        for name, (lo, hi) in gap.items():
            assert lo <= values[name] <= hi
            assert isinstance(values[name], int) == name.startswith("latency")
        config = s.config()
        check_training(config)
        cfg = make_config(**config)
        assert cfg.latency_steps == values["latency_steps"]
        assert cfg.actuator_tau == (values["actuator_tau"],) * 2
    assert {dict(s.gap)["latency_steps"] for s in drawn} == {0, 1, 2, 3, 4}
    taus = [dict(s.gap)["actuator_tau"] for s in drawn]
    assert min(taus) < 0.03 and max(taus) > 0.27
    assert "gap=(('latency_steps'," in repr(drawn[0])
