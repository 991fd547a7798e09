"""The batched rollout (agents.common.rollout) against the per-scenario rollouts it replaced, bit for bit.

The references are the harness's loops before the batched rollout (``_rollout_vector``: all seeds of
one scenario in one vector env; ``_rollout_formation``: one ``formation_v1.parallel_env`` per seed),
kept here, and only here, as the oracle.  The grid: 3 maneuvers x 2 slots x 2 noise levels x 3 seeds,
100 steps, with ``r_max = 3.2`` so that the far slot at 3 px loses some followers early (ended rows
inside a live group, and groups that end before the others).  The harness itself
(:func:`agents.benchmark.harness.run`) is checked against the same oracle, record for record, and
with two workers against one.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

import numpy as np
import pytest

from agents.benchmark import harness
from agents.common.parallel import Job, run_jobs
from agents.common.rollout import Group, Step, policy_key, rollout
from baselines import FeedbackLinearizationPolicy, ObserverLinearPolicy
from vfl_env.sim.config import make_config

MANEUVERS = ("paper", "weave", "stop_and_go")
SLOTS = ((1.5, 1.0), (2.5, 1.5))
NOISE = (0.0, 3.0)
SEEDS = (0, 1, 2)
STEPS = 100
BASE = {"max_steps": STEPS, "r_max": 3.2}
POLICIES = {"observer": ObserverLinearPolicy.from_env, "fl": FeedbackLinearizationPolicy.from_env}
SERIES = ("formation_error", "relative_state", "action", "leader_pose", "follower_pose")


# ----------------------------------------------------------------------------- the oracle
# the harness's per-scenario loops before agents.common.rollout, verbatim
def _no_tick(episodes: int, step: int, horizon: int) -> None:
    """Progress callback of the rollouts: ``episodes`` just finished, at ``step`` of ``horizon``."""


def _rollout_vector(build, env_kwargs: dict, seeds: Sequence[int], start: str,
                    tick: Callable[[int, int, int], None] = _no_tick) -> dict[str, np.ndarray]:
    """All seeds of one (policy, scenario) at once; arrays ``(S, T, ...)``, NaN after an end."""
    from vfl_env import FollowTheLeaderVectorEnv

    env = FollowTheLeaderVectorEnv(num_envs=len(seeds), **env_kwargs)
    policy = build(env)
    cfg = env.config
    options = {"relative_state": np.r_[cfg.zeta * cfg.slots[0], 0.0]} if start == "slot" else None
    obs, info = env.reset(seed=[int(s) for s in seeds], options=options)
    s, horizon = len(seeds), cfg.horizon
    out = {
        "error": np.full((s, horizon + 1, 1), np.nan),
        "rel": np.full((s, horizon + 1, 1, 3), np.nan),
        "action": np.full((s, horizon, 1, 2), np.nan),
        "leader_xy": np.full((s, horizon + 1, 2), np.nan),
        "follower_xy": np.full((s, horizon + 1, 1, 2), np.nan),
    }

    def record(k, rows):
        out["error"][rows, k, 0] = info["formation_error"][rows]
        out["rel"][rows, k, 0] = info["relative_state"][rows]
        out["leader_xy"][rows, k] = info["leader_pose"][rows, :2]
        out["follower_xy"][rows, k, 0] = info["follower_pose"][rows, :2]

    record(0, np.arange(s))
    steps = np.zeros(s, dtype=int)
    reason = np.full(s, "", dtype=object)
    live = np.ones(s, dtype=bool)
    state, first = None, True
    for k in range(horizon):
        action, state = policy.predict(obs, state=state, episode_start=np.full(s, first), deterministic=True)
        first = False  # the policy is a CheckedPolicy: action is finite, (S, 2), in [-1, 1]
        obs, _, terminated, truncated, info = env.step(action)
        rows = np.flatnonzero(live)
        out["action"][rows, k, 0] = action[rows]
        record(k + 1, rows)
        steps[rows] = k + 1
        done = (terminated | truncated) & live
        for i in np.flatnonzero(done):
            reason[i] = harness.end_reason_name(info["end_reason"][i])
        live &= ~done
        tick(int(done.sum()), k + 1, horizon)
        if not live.any():
            break
    env.close()
    out.update(steps=steps[:, None], end_reason=reason[:, None], dt=cfg.dt, zeta=cfg.zeta, slots=cfg.slots)
    return out


def _record(run: dict, k: int, live: list, agents: list, infos: dict, parents) -> None:
    for a in live:
        i = agents.index(a)
        run["error"][k, i] = infos[a]["formation_error"]
        run["rel"][k, i] = infos[a]["relative_state"]
        run["follower_xy"][k, i] = infos[a]["follower_pose"][:2]
        if parents[i] < 0:
            run["leader_xy"][k] = infos[a]["leader_pose"][:2]


def _rollout_formation(build, env_kwargs: dict, seeds: Sequence[int], start: str,
                       tick: Callable[[int, int, int], None] = _no_tick) -> dict[str, np.ndarray]:
    """Each seed in its own ParallelEnv run; the policy sees all N followers as a batch."""
    from vfl_env import formation_v1

    runs = []
    for seed in seeds:
        env = formation_v1.parallel_env(**env_kwargs)
        policy = build(env)
        cfg = env.config
        n, agents, horizon = cfg.n_followers, list(env.possible_agents), env.max_cycles
        options = {"relative_state": np.c_[cfg.zeta * cfg.slots, np.zeros(n)]} if start == "slot" else None
        obs, infos = env.reset(seed=int(seed), options=options)
        run = {"error": np.full((horizon + 1, n), np.nan), "rel": np.full((horizon + 1, n, 3), np.nan),
               "action": np.full((horizon, n, 2), np.nan), "leader_xy": np.full((horizon + 1, 2), np.nan),
               "follower_xy": np.full((horizon + 1, n, 2), np.nan),
               "end_reason": np.full(n, "", dtype=object), "steps": np.zeros(n, dtype=int)}

        last = np.stack([obs[a] for a in agents])
        _record(run, 0, agents, agents, infos, cfg.parents)
        state, first = None, True
        for k in range(horizon):
            if not env.agents:
                break
            action, state = policy.predict(last, state=state, episode_start=np.full(n, first),
                                           deterministic=True)
            first = False  # a CheckedPolicy: finite, (N, 2), in [-1, 1]
            live = list(env.agents)
            obs, _, term, trunc, infos = env.step({a: action[agents.index(a)] for a in live})
            for a in live:
                i = agents.index(a)
                run["action"][k, i] = action[i]
                last[i] = obs[a]
                run["steps"][i] = k + 1
                if term[a] or trunc[a]:
                    run["end_reason"][i] = harness.end_reason_name(infos[a]["end_reason"])
            _record(run, k + 1, live, agents, infos, cfg.parents)
            if (k + 1) % 100 == 0:
                tick(0, k + 1, horizon)
        tick(1, horizon, horizon)
        env.close()
        runs.append(run)
    out = {key: np.stack([r[key] for r in runs]) for key in runs[0]}
    out.update(dt=cfg.dt, zeta=cfg.zeta, slots=cfg.slots)
    return out




def _harness():
    """The oracle's loops and the harness's metrics, as one namespace."""
    import types

    return types.SimpleNamespace(_rollout_vector=_rollout_vector, _rollout_formation=_rollout_formation,
                                 _episode_metrics=harness._episode_metrics,
                                 end_reason_name=harness.end_reason_name)


def grid(**extra) -> list[dict]:
    return [{**BASE, **extra, "maneuver": m, "desired": slot, "noise_std": noise}
            for m in MANEUVERS for slot in SLOTS for noise in NOISE]


def as_harness(ep, parents) -> dict:
    """An Episodes in the harness's form (the dict ``_rollout_vector`` returns)."""
    ev = _harness()
    roots = [i for i, p in enumerate(parents) if p < 0]
    return {"error": ep["formation_error"], "rel": ep["relative_state"], "action": ep["action"],
            "leader_xy": np.fmax.reduce(ep["leader_pose"][:, :, roots, :2], axis=2),
            "follower_xy": ep["follower_pose"][..., :2], "steps": ep.steps,
            "end_reason": np.vectorize(ev.end_reason_name, otypes=[object])(ep.end_reason),
            "dt": ep.dt, "zeta": ep.zeta, "slots": ep.slots}


def same_value(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def assert_same(new: dict, old: dict, where: str) -> None:
    for key in ("error", "rel", "action", "leader_xy", "follower_xy", "steps"):
        assert new[key].shape == old[key].shape, (where, key)
        assert np.array_equal(new[key], old[key], equal_nan=True), (where, key)
    assert np.array_equal(new["end_reason"].astype(str), old["end_reason"].astype(str)), where
    ev = _harness()
    for j in range(new["steps"].shape[0]):
        for i in range(new["steps"].shape[1]):
            a = ev._episode_metrics(new, j, i, late=2.0, settle_threshold=0.05)
            b = ev._episode_metrics(old, j, i, late=2.0, settle_threshold=0.05)
            assert a.keys() == b.keys() and all(same_value(a[k], b[k]) for k in a), (where, j, i, a, b)


@pytest.mark.parametrize("name", sorted(POLICIES))
def test_single_followers_equal_per_scenario_rollouts(name):
    build = POLICIES[name]
    configs = grid()
    out = rollout(build, [Group(c, SEEDS, label=k) for k, c in enumerate(configs)], record=SERIES)
    ended = 0
    for k, (ep, config) in enumerate(zip(out, configs)):
        assert ep.label == k and ep["formation_error"].shape == (len(SEEDS), STEPS + 1, 1)
        old = _harness()._rollout_vector(build, config, SEEDS, "random")
        assert_same(as_harness(ep, (-1,)), old, f"{name} {config}")
        ended += int((ep.steps < STEPS).sum())
    assert 0 < ended < len(configs) * len(SEEDS)  # some rows ended early, in groups that went on


@pytest.mark.parametrize("name", sorted(POLICIES))
def test_chain_of_three_equals_per_seed_parallel_envs(name):
    build = POLICIES[name]
    configs = grid(n_followers=3, formation="chain")
    out = rollout(build, [Group(c, SEEDS) for c in configs], record=SERIES)
    reasons = set()
    for ep, config in zip(out, configs):
        assert ep["formation_error"].shape == (len(SEEDS), STEPS + 1, 3)
        old = _harness()._rollout_formation(build, config, SEEDS, "random")
        assert_same(as_harness(ep, ep.parents), old, f"{name} {config}")
        reasons |= set(ep.end_reason.ravel().tolist())
    assert 4 in reasons and reasons & {1, 2, 3}  # some followers lasted, some ended early


def test_groups_with_other_dt_horizon_and_start_get_their_own_policy():
    build = ObserverLinearPolicy.from_env
    slot = (1.5, 1.0)
    configs = [{"maneuver": "paper", "desired": slot, "dt": 0.05, "max_steps": 80},
               {"maneuver": "weave", "desired": (2.0, -0.5), "dt": 0.04, "max_steps": 50, "noise_std": 1.0},
               {"maneuver": "weave", "desired": slot, "dt": 0.05, "max_steps": 30}]
    start = {"relative_state": np.r_[np.asarray(slot), 0.0]}
    built = []

    def factory(env):
        built.append(env.config.dt)
        return build(env)

    groups = [Group(configs[0], SEEDS), Group(configs[1], (4, 5)), Group(configs[2], SEEDS, options=start)]
    out = rollout(factory, groups, record=SERIES)
    assert built == [0.05, 0.04]  # one policy per policy_key: the dt differs, the maneuver does not
    assert policy_key(make_config(**configs[0])) == policy_key(make_config(**configs[2]))
    for ep, g, begin in zip(out, groups, ("random", "random", "slot")):
        old = _harness()._rollout_vector(build, dict(g.config), g.seeds, begin)
        assert_same(as_harness(ep, (-1,)), old, str(g.config))
    assert [ep.horizon for ep in out] == [80, 50, 30]


def test_rows_with_a_policy_each_and_one_predict_per_policy():
    """A tuner's layout: candidates x seeds as rows of one env, each candidate its own policy."""
    calls = []

    class Counting:
        def __init__(self, policy):
            self.policy = policy

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            calls.append((id(self), obs.shape[0]))
            return self.policy.predict(obs, state, episode_start, deterministic)

    config = {**BASE, "maneuver": "weave", "desired": (2.5, 1.5), "noise_std": 3.0}
    env_config = make_config(**config)
    a = Counting(ObserverLinearPolicy.from_env(env_config))
    b = Counting(FeedbackLinearizationPolicy.from_env(env_config))
    mixed = rollout(None, [Group(config, SEEDS + SEEDS, policy=[a] * 3 + [b] * 3),
                           Group(config, SEEDS, policy=b)], record=SERIES)
    assert {n for who, n in calls if who == id(a)} == {3} and {n for who, n in calls if who == id(b)} == {6}
    assert len(calls) == 2 * mixed[0].steps.max()  # one predict per policy and step
    alone = {name: rollout(p, [Group(config, SEEDS)], record=SERIES)[0] for name, p in (("a", a), ("b", b))}
    for key in SERIES:
        assert np.array_equal(mixed[0][key][:3], alone["a"][key], equal_nan=True), key
        assert np.array_equal(mixed[0][key][3:], alone["b"][key], equal_nan=True), key
        assert np.array_equal(mixed[1][key], alone["b"][key], equal_nan=True), key


def test_batch_group_predicts_per_group_and_keeps_the_results():
    configs = grid()[:4]
    calls = []

    class Counting:
        def __init__(self, env):
            self.policy = ObserverLinearPolicy.from_env(env)

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            calls.append(obs.shape[0])
            return self.policy.predict(obs, state, episode_start, deterministic)

    groups = [Group(c, SEEDS) for c in configs]
    per_group = rollout(Counting, groups, batch="group")
    assert set(calls) == {len(SEEDS)}
    calls.clear()
    together = rollout(Counting, groups)
    assert set(calls) == {len(SEEDS) * len(configs)}
    for x, y in zip(per_group, together):
        for key in x.series:
            assert np.array_equal(x[key], y[key], equal_nan=True)


@pytest.fixture(name="one_torch_thread")
def one_torch_thread_fixture():
    """torch on one thread (two threads on a busy 2-core machine spin for seconds per call)."""
    torch = pytest.importorskip("torch")
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.mark.parametrize("batch", ["group", "all"])
def test_the_shipped_model_equals_the_per_scenario_loop(one_torch_thread, batch):
    """SB3's deterministic actions are a numpy pass that gives a row the same action in any batch, so
    one predict for every group (``batch="all"``) equals the per-scenario loop as ``"group"`` does."""
    from agents.policies import make_policy, policy_env_keywords

    keywords = policy_env_keywords("pretrained")
    build = functools.partial(make_policy, "pretrained")
    configs = [{**c, **keywords, "max_steps": 40} for c in grid()[:4]]
    out = rollout(build, [Group(c, SEEDS) for c in configs], record=SERIES, batch=batch)
    for ep, config in zip(out, configs):
        old = _harness()._rollout_vector(build, config, SEEDS, "random")
        assert_same(as_harness(ep, (-1,)), old, str(config))


def test_workers_give_the_results_of_one_process():
    configs = grid()[:6]
    jobs = [Job(POLICIES[name], [Group(c, SEEDS, label=(name, k)) for k, c in enumerate(configs)],
                {"record": SERIES}) for name in sorted(POLICIES)]
    done = []
    one = run_jobs(jobs, workers=1)
    two = run_jobs(jobs, workers=2, on_result=lambda i, result: done.append(i))
    assert sorted(done) == [0, 1]
    for a_job, b_job in zip(one, two):
        for a, b in zip(a_job, b_job):
            assert a.label == b.label and np.array_equal(a.steps, b.steps)
            assert np.array_equal(a.end_reason, b.end_reason)
            for key in SERIES:
                assert np.array_equal(a[key], b[key], equal_nan=True), (a.label, key)


def test_fixed_steps_run_through_autoresets_as_a_hand_loop():
    """``steps=K``: the soak's loop (NEXT_STEP autoreset, restart flagged over both steps)."""
    from vfl_env import FollowTheLeaderVectorEnv

    config = {**BASE, "maneuver": "weave", "desired": (2.5, 1.5), "noise_std": 3.0, "max_steps": 40}
    seen = []
    ep = rollout(ObserverLinearPolicy.from_env, [Group(config, SEEDS)], steps=90,
                 record=("formation_error", "action"), callback=lambda s: seen.append(s))[0]
    env = FollowTheLeaderVectorEnv(num_envs=len(SEEDS), **config)
    policy = ObserverLinearPolicy.from_env(env)
    obs, info = env.reset(seed=list(SEEDS))
    errors, actions = [info["formation_error"]], []
    state, starts, prev = None, np.ones(len(SEEDS), dtype=bool), np.zeros(len(SEEDS), dtype=bool)
    for _ in range(90):
        action, state = policy.predict(obs, state=state, episode_start=starts)
        obs, _, terminated, truncated, info = env.step(action)
        errors.append(info["formation_error"])
        actions.append(action)
        done = terminated | truncated
        starts, prev = done | prev, done
    assert np.array_equal(ep["formation_error"][:, :, 0], np.array(errors).T)
    assert np.array_equal(ep["action"][:, :, 0], np.transpose(actions, (1, 0, 2)))
    assert [s.k for s in seen] == list(range(91)) and all(isinstance(s, Step) for s in seen)
    assert seen[0].action is None and np.array_equal(seen[0].info["formation_error"], errors[0])
    assert np.all(ep.steps <= 40) and isinstance(seen[-1].state, np.ndarray)


def test_callback_sees_every_step_of_every_live_group():
    seen = []
    groups = [Group({**BASE, "maneuver": "paper", "max_steps": 12}, (0,)),
              Group({**BASE, "maneuver": "weave", "max_steps": 7, "n_followers": 2}, (0, 1))]
    out = rollout(ObserverLinearPolicy.from_env, groups, callback=seen.append)
    assert [(s.group, s.k) for s in seen if s.group == 1] == [(1, k) for k in range(8)]
    assert [s.k for s in seen[:2]] == [0, 0] and len([s for s in seen if s.group == 0]) == 13
    last = [s for s in seen if s.group == 1][-1]
    assert last.ended.all() and last.live.shape == (2, 2) and out[1].end_reason.tolist() == [[4, 4]] * 2


def test_bad_input_is_refused_before_any_work():
    good = Group({"maneuver": "paper", "max_steps": 5}, (0,))
    build = ObserverLinearPolicy.from_env
    cases = [
        (lambda: rollout(build, []), "groups must be a non-empty list"),
        (lambda: rollout(build, [good], record=("poses",)), "record must name"),
        (lambda: rollout(build, [Group({"maneuver": "paper"}, ())]), "seeds must be a non-empty"),
        (lambda: rollout(build, [Group({"maneuver": "paper"}, (0, 1), options=[None])]), "one entry per"),
        (lambda: rollout(build, [Group({"bogus": 1}, (0,))]), r"groups\[0\].config"),
        (lambda: rollout(build, [good], steps=0), "steps must be None"),
        (lambda: rollout(build, [good], batch="rows"), "batch must be"),
        (lambda: rollout(None, [good]), "has no policy"),
        (lambda: rollout(lambda env: None, [good]), "has no predict"),
        (lambda: run_jobs([Job(build, [good])], workers=0), "workers must be"),
        (lambda: run_jobs([Job(build, [good], {"callback": print})] * 2, workers=2),
         "cannot cross processes"),
    ]
    for call, message in cases:
        with pytest.raises(ValueError, match=message):
            call()


# ----------------------------------------------------------------------------- the harness
def reference_run(specs, maneuvers, seeds, noise_levels, slots, n_followers=1, start="random", **config):
    """``harness.run``'s records and series as the per-scenario harness made them (its loop over
    slot x maneuver x noise x policy, one rollout each, a fresh policy per scenario)."""
    from agents.policies import make_policy, policy_env_keywords

    loop = _rollout_formation if n_followers > 1 else _rollout_vector
    group = {"n_followers": n_followers, "formation": "chain"} if n_followers > 1 else {}
    records, series = [], {}
    for slot in slots:
        for m in maneuvers:
            for noise in noise_levels:
                for spec in specs:
                    kwargs = {**config, "maneuver": m, "desired": slot, "noise_std": float(noise),
                              **policy_env_keywords(spec), **group}
                    out = loop(functools.partial(make_policy, spec), kwargs, seeds, start)
                    label = harness.slot_label(slot)
                    for j, seed in enumerate(seeds):
                        for i in range(out["error"].shape[2]):
                            rec = {"policy": spec, "maneuver": m, "slot": label, "noise_std": float(noise),
                                   "seed": int(seed), "follower": i}
                            rec.update(harness._episode_metrics(out, j, i, late=5.0, settle_threshold=0.05))
                            records.append(rec)
                    series[(spec, m, label, float(noise))] = out
    return records, series


def assert_same_records(new: list[dict], old: list[dict]) -> None:
    assert len(new) == len(old)
    for a, b in zip(new, old):
        assert a.keys() == b.keys() and all(same_value(a[k], b[k]) for k in a), (a, b)


@pytest.mark.parametrize("n_followers", [1, 3])
def test_the_harness_equals_the_per_scenario_harness(n_followers, one_torch_thread):
    """Every record and series of ``harness.run`` (one batched rollout per policy) equals the old
    per-scenario harness's, the shipped SB3 follower included (its numpy pass gives a row the same
    action in any batch)."""
    specs = ["observer", "fl-speed", "fl-full"] + (["pretrained"] if n_followers == 1 else [])
    grid_ = {"maneuvers": ["paper", "stop_and_go"], "seeds": [0, 1], "noise_levels": [0.0, 3.0],
             "slots": list(SLOTS)}
    extra = {"max_steps": 80 if n_followers == 1 else 60, "r_max": 3.2}
    bench = harness.run(specs, **grid_, n_followers=n_followers, progress=False, **extra)
    records, series = reference_run(specs, **grid_, n_followers=n_followers, **extra)
    assert_same_records(bench.records, records)
    assert list(bench.series) == list(series)
    for key, old in series.items():
        new = bench.series[key]
        for name in ("error", "leader_xy", "follower_xy"):
            assert np.array_equal(new[name], old[name], equal_nan=True), (key, name)
        assert np.array_equal(new["image_xy"], old["rel"][..., :2] / old["zeta"], equal_nan=True), key
    assert {r["end_reason"] for r in bench.records} > {"time_limit"}  # some episodes ended early


def test_the_harness_with_a_slot_start_and_a_config_dict(one_torch_thread):
    kw = {"seeds": [3, 4], "noise_levels": [1.0], "slots": [(2.5, 1.5)], "start": "slot"}
    bench = harness.run(["observer", "fl-tuned"], ["weave"], progress=False, config={"dt": 0.1},
                        max_steps=50, **kw)
    records, _ = reference_run(["observer", "fl-tuned"], ["weave"], **kw, dt=0.1, max_steps=50)
    assert_same_records(bench.records, records)
    assert bench.settings["config"] == {"dt": 0.1, "max_steps": 50}
    with pytest.raises(ValueError, match="both in config= and as keywords"):
        harness.run(["observer"], ["weave"], config={"dt": 0.1}, dt=0.2, progress=False)
    with pytest.raises(ValueError, match="workers must be"):
        harness.run(["observer"], ["weave"], workers=0, progress=False)


def test_the_harness_with_two_workers_equals_one():
    kw = {"maneuvers": ["paper", "weave"], "seeds": [0, 1], "noise_levels": [0.0, 1.0],
          "slots": [(1.5, 1.0), (1.0, -1.0)], "max_steps": 60, "progress": False}
    specs = ["pretrained", "observer-tuned", "fl-speed"]
    one = harness.run(specs, workers=1, **kw)
    two = harness.run(specs, workers=2, **kw)
    assert_same_records(two.records, one.records)
    assert list(two.series) == list(one.series)
    for key in one.series:
        for name, value in one.series[key].items():
            assert np.array_equal(two.series[key][name], value, equal_nan=True), (key, name)


def test_a_callback_that_returns_true_stops_every_group_after_that_step():
    groups = [Group({**BASE, "maneuver": "paper", "max_steps": 30}, (0, 1)),
              Group({**BASE, "maneuver": "weave", "max_steps": 30}, (2,))]
    full = rollout(ObserverLinearPolicy.from_env, groups, record=("formation_error", "action"))
    seen = []

    def stop_at_12(step):
        seen.append((step.group, step.k))
        return step.k == 12 and step.group == 0

    out = rollout(ObserverLinearPolicy.from_env, groups, record=("formation_error", "action"),
                  callback=stop_at_12)
    assert max(k for _, k in seen) == 12 and (1, 12) in seen  # the step is finished for every group
    for a, b in zip(out, full):
        assert a.horizon == 12 and a["formation_error"].shape[1] == 13 and a["action"].shape[1] == 12
        assert np.array_equal(a["formation_error"], b["formation_error"][:, :13], equal_nan=True)
        assert np.array_equal(a.steps, np.minimum(b.steps, 12))
