"""The in-distribution test draws (vfl evaluate --maneuvers train:K --slots train:K)."""

import pytest

from agents.benchmark.distribution import (
    TEST_SEED,
    check_training,
    expand_test_maneuvers,
    expand_test_slots,
    in_distribution_draws,
    is_held_out_slot,
    sample_scenarios,
)
from agents.training.validation import VALIDATION_SEED, check_disjoint
from vfl_env.sim.maneuvers import RandomManeuver


def test_train_k_expands_to_the_first_k_test_draws_in_place():
    draws = in_distribution_draws(3)
    assert draws == sample_scenarios(3, seed=TEST_SEED)
    leaders = expand_test_maneuvers(["weave", "train:3", "paper"])
    assert leaders[0] == "weave" and leaders[-1] == "paper"
    assert [name for name, _ in leaders[1:4]] == ["train0", "train1", "train2"]
    assert [m for _, m in leaders[1:4]] == [s.maneuver for s in draws]
    assert all(isinstance(m, RandomManeuver) for _, m in leaders[1:4])
    assert expand_test_slots([(1.5, 1.0), "train:3"]) == [(1.5, 1.0), *[s.desired for s in draws]]


def test_the_test_draws_are_training_cases_no_run_or_validation_uses():
    assert TEST_SEED != VALIDATION_SEED
    for s in in_distribution_draws(64):
        check_training(s.config())
        assert not is_held_out_slot(s.desired)
    for run_seed in range(5):  # no training draw of a run (seed s uses s * 1e6 + d, d < 1e6)
        check_disjoint(TEST_SEED, run_seed, 10_000)
    assert in_distribution_draws(4) != sample_scenarios(4, seed=VALIDATION_SEED)


@pytest.mark.parametrize("text", ["train:0", "train:65", "train:x", "train:", "train:-1"])
def test_a_bad_count_is_refused_naming_the_flag(text):
    with pytest.raises(ValueError, match=r"--maneuvers .*train:K takes K in 1\.\.64"):
        expand_test_maneuvers([text])
    with pytest.raises(ValueError, match=r"--slots .*1\.\.64"):
        expand_test_slots([text])


def test_vfl_evaluate_scores_the_test_draws(capsys):
    from agents.cli import main

    assert main(["evaluate", "--policies", "observer", "--maneuvers", "train:2", "--slots", "train:1",
                 "--seeds", "1", "--noise", "0", "--max-steps", "40", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "| train0 |" in out and "| train1 |" in out
    with pytest.raises(SystemExit, match="--slots 'train:99'"):
        main(["evaluate", "--policies", "observer", "--slots", "train:99", "--seeds", "1"])
