"""Seeds the commands cannot carry are refused before any work, never wrapped: vfl evaluate's
--seed-offset (tables of 64-bit signed seeds), vfl train's --seed (SB3 seeds numpy with 32 bits)."""

import pytest

from agents.cli import main as cli


def _never(*_args, **_kwargs):
    raise AssertionError("the work started before the seeds were checked")


@pytest.mark.parametrize("offset, seeds", [(2**64, 1), (2**63, 1), (2**63 - 2, 3), (-1, 2)])
def test_evaluate_refuses_seeds_past_63_bits(monkeypatch, offset, seeds):
    import agents.benchmark.harness

    monkeypatch.setattr(agents.benchmark.harness, "run", _never)
    with pytest.raises(SystemExit, match=r"^vfl evaluate: --seed-offset must be an integer >= 0 with "
                                         r"--seed-offset \+ --seeds <= 2\*\*63 .*got --seed-offset "
                                         f"{offset} with --seeds {seeds}$"):
        cli(["evaluate", "--policies", "fl-speed", "--seed-offset", str(offset), "--seeds", str(seeds)])


def test_evaluate_takes_the_last_63_bit_seed(monkeypatch):
    import agents.benchmark.harness

    got = {}

    def fake(policies, maneuvers, seeds, *args, **kwargs):
        got["seeds"] = list(seeds)
        raise ValueError("stop here")

    monkeypatch.setattr(agents.benchmark.harness, "run", fake)
    with pytest.raises(SystemExit, match="stop here"):
        cli(["evaluate", "--policies", "fl-speed", "--seed-offset", str(2**63 - 2), "--seeds", "2"])
    assert got["seeds"] == [2**63 - 2, 2**63 - 1]


@pytest.mark.parametrize("seed", [2**32, 2**64, -1])
def test_train_refuses_a_seed_sb3_cannot_take(tmp_path, monkeypatch, seed):
    import agents.training.build

    monkeypatch.setattr(agents.training.build, "setup", _never)
    with pytest.raises(SystemExit, match=r"^vfl train: seed must be an integer in \[0, 2\*\*32 - 1\] .*got "
                                         f"{seed}$"):
        cli(["train", "--no-progress", "--save-dir", str(tmp_path / "run"), "--seed", str(seed)])
    assert not (tmp_path / "run").exists()
