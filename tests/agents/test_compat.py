"""The old flat paths of ``agents`` (before it was regrouped by job) still import, and each old name is
the very object of its new home; the shipped hyperparameter files' old class names still read."""

import importlib

import pytest

#: old module -> new module (each old one a thin re-export with a deprecation note)
MOVED = {
    "agents.evaluate": "agents.benchmark.harness",
    "agents.evaluate_tables": "agents.benchmark.results",
    "agents.distribution": "agents.benchmark.distribution",
    "agents.specs": "agents.policies.specs",
    "agents.wrappers": "agents.policies.wrappers",
    "agents.features": "agents.policies.features",
    "agents.history": "agents.policies.history",
    "agents.sb3_policy": "agents.policies.sb3",
    "agents.sb3_vec": "agents.training.vec",
    "agents.shaping": "agents.training.shaping",
    "agents.benchmarl_task": "agents.training.benchmarl_task",
    "agents.train": "agents.training.train",
    "agents.tune": "agents.tuning.tune",
    "agents.rllib": "agents.training.rllib",
    "agents.rllib.env": "agents.training.rllib.env",
    "agents.rllib.policy": "agents.policies.rllib",
}
#: optional libraries a module needs at import
NEEDS = {"agents.benchmarl_task": "benchmarl", "agents.rllib.env": "ray"}


def _public(module) -> list[str]:
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n, v in vars(module).items() if not n.startswith("_")
                 and getattr(v, "__module__", None) == module.__name__]
    return list(names)


@pytest.mark.parametrize("old,new", sorted(MOVED.items()))
def test_old_module_reexports_every_public_name_of_the_new_one(old, new):
    if old in NEEDS:
        pytest.importorskip(NEEDS[old])
    old_mod, new_mod = importlib.import_module(old), importlib.import_module(new)
    assert old_mod.__doc__.startswith(f"Deprecated location: moved to {new};")
    names = _public(new_mod)
    assert names, new
    for name in names:
        assert getattr(old_mod, name) is getattr(new_mod, name), (old, name)


def test_the_documented_old_names():
    import agents.benchmark.harness as harness
    import agents.evaluate
    import agents.policies.registry as registry
    import agents.policies.sb3 as sb3
    import agents.sb3_policy
    import agents.training.train as train
    import agents.wrappers
    from agents.policies.wrappers import FeatureObservation, HistoryObservation

    assert agents.evaluate.run is harness.run and agents.evaluate.Benchmark is harness.Benchmark
    assert agents.evaluate.end_reason_name is harness.end_reason_name
    assert agents.evaluate.DEFAULT_POLICIES is harness.DEFAULT_POLICIES
    assert agents.wrappers.HistoryObservation is HistoryObservation
    assert agents.wrappers.FeatureObservation is FeatureObservation
    assert agents.sb3_policy.SB3Policy is sb3.SB3Policy
    assert agents.train.TrainArgs is train.TrainArgs and agents.train.main is train.main
    import agents.policies

    for name in registry.__all__:
        assert getattr(agents.policies, name) is getattr(registry, name), name


def test_the_old_wrapper_names_of_a_zoo_file_still_read():
    from agents.training.zoo import read_entry

    def entry(wrappers: str, shaping: str) -> dict:
        return {"env_wrapper": [{f"{wrappers}.FeatureObservation": {"features": "slot_error"}},
                                {f"{wrappers}.HistoryObservation": {"length": 3}}],
                "vec_env_wrapper": [{f"{shaping}.VecRewardShaping": {"failure_penalty": 2.0}}]}

    old = read_entry(entry("agents.wrappers", "agents.shaping"))
    new = read_entry(entry("agents.policies.wrappers", "agents.training.shaping"))
    assert old == new and old["history"] == 3 and old["features"] == "slot_error"
    assert old["failure_penalty"] == 2.0


def test_the_entry_point_is_the_function_main():
    import agents.cli
    import agents.cli.vfl

    assert agents.cli.main is agents.cli.vfl.main  # the console script is agents.cli:main
