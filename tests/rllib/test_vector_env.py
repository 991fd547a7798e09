"""The FormationVectorEnv multi-agent env equals B PettingZoo-wrapped formations, copy for copy."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ray.rllib", reason="Ray RLlib is not installed (the rllib extra: make test-rllib)")

import vfl_env  # noqa: E402

if not hasattr(vfl_env, "FormationVectorEnv"):
    pytest.skip("this vfl_env has no FormationVectorEnv", allow_module_level=True)

from agents.training.rllib.env import FormationPettingZooEnv  # noqa: E402
from agents.training.rllib.vector_env import FormationVectorMultiAgentEnv  # noqa: E402


@pytest.mark.parametrize("formation", ["chain", "wedge"])
def test_copies_match_pettingzoo_formations_until_the_episode_ends(formation):
    b, n, seed = 3, 3, 11
    kwargs = {"n_followers": n, "formation": formation, "noise_std": 1.0, "max_steps": 120}
    vec = FormationVectorMultiAgentEnv(b, **kwargs)
    refs = [FormationPettingZooEnv(vfl_env.formation_v1.parallel_env(**kwargs)) for _ in range(b)]
    obs, _ = vec.reset(seed=seed)
    ref_obs = [r.reset(seed=seed + c)[0] for c, r in enumerate(refs)]
    rng = np.random.default_rng(0)
    ended = False
    for _ in range(200):
        for c in range(b):
            for a, o in ref_obs[c].items():
                np.testing.assert_array_equal(obs[f"copy{c}_{a}"], o)
        acts = {c: {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in refs[c].par_env.agents}
                for c in range(b)}
        obs, rew, term, trunc, _ = vec.step({f"copy{c}_{a}": u for c in acts for a, u in acts[c].items()})
        ref_obs = []
        for c, r in enumerate(refs):
            if not acts[c]:  # this copy has ended; the vector env reports nothing of it
                assert not any(k.startswith(f"copy{c}_") for k in rew)
                ref_obs.append({})
                continue
            o, rr, tt, tr, _ = r.step(acts[c])
            ref_obs.append(o)
            for a in rr:
                key = f"copy{c}_{a}"
                assert rew[key] == pytest.approx(rr[a], abs=0, rel=0)
                assert (term[key], trunc[key]) == (tt[a], tr[a])
        live = sorted(f"copy{c}_{a}" for c, r in enumerate(refs) for a in r.par_env.agents)
        assert sorted(vec.agents) == live
        if term["__all__"] or trunc["__all__"]:
            ended = True
            assert not live
            break
    assert ended  # max_steps=120 ends every copy


def test_ppo_trains_on_the_vector_env_with_a_remote_runner(tmp_path):
    import ray

    from agents.policies.rllib import read_meta
    from agents.training.rllib.train import RLlibTrainArgs, main

    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING", log_to_driver=False)
    try:
        summary = main(RLlibTrainArgs(env_runners=1, iterations=1, copies=4, save_dir=str(tmp_path),
                                      eval_seeds=0, progress_bar=False,
                                      overrides={"train_batch_size_per_learner": 100, "minibatch_size": 100,
                                                 "num_epochs": 1}))
    finally:
        ray.shutdown()
    assert summary["rllib_env"] == "vector"  # auto picks it where FormationVectorEnv exists
    assert summary["follower_steps"] > summary["env_steps"]  # 4 formations x 3 followers per env step
    assert read_meta(tmp_path)["rllib_env"] == "vector"


def test_groups_are_played_in_turn_from_the_offset():
    env = FormationVectorMultiAgentEnv(2, n_followers=2, groups=[{"noise_std": 0.0}, {"noise_std": 1.0},
                                                                  {"noise_std": 2.0}], offset=1)
    noise = []
    for e in range(4):
        env.reset(seed=3 if e == 0 else None)
        noise.append(env.venv.config.noise_std)
    assert noise == [1.0, 2.0, 0.0, 1.0]
    with pytest.raises(ValueError, match="groups must hold at least one"):
        FormationVectorMultiAgentEnv(2, groups=[])
