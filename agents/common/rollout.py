"""One batched rollout: every scenario x seed of a policy in lockstep, one ``predict`` per step.

A :class:`Group` is one env config (any :class:`vfl_env.sim.WorldConfig` keywords: maneuver,
``desired``, ``noise_std``, ``dropout``, ``dt``, ``max_steps``, ``n_followers``, ``formation``,
``sensing``, ``leader_velocity``, ...) with its seeds, one row each.  :func:`rollout` builds one
public env per group, a :class:`vfl_env.FollowTheLeaderVectorEnv` of B = ``len(seeds)`` rows or, for
``n_followers > 1``, a :class:`vfl_env.FormationVectorEnv` of B copies (row i reset with
``seeds[i]``: trajectory-identical to one ``gym.make`` env, or one ``formation_v1.parallel_env``,
per seed), and steps all groups together: each step the observations of every row a policy serves
(all groups, all followers) go to that policy in ONE ``predict`` call, the actions are split back and
every group's env steps.  Groups may differ in anything, horizons included (``dt``, ``max_steps``).

**Rows that ended.**  A row (a follower) stops being recorded in the step it ends (collision, loss of
sight, parent lost, time limit); a group stops stepping when all its rows ended.  The batch a policy
sees never changes during a rollout: an ended row stays in it, fed the observation its env gives
(or, once its group stopped, the last one) with ``episode_start=True``, so that a stateful policy
restarts it every step (its state stays bounded) and its actions are ignored.  So a row's result
depends on the other rows only if the policy mixes rows: the baselines and the observer (whose
state is per row) do not; torch matmuls can, in the last bits, with the batch size and the thread
count (``batch="group"`` then calls ``predict`` once per group instead, with exactly the batches
of a per-scenario rollout).

**Policies.**  ``policy`` is an object with SB3's ``predict(obs, state, episode_start,
deterministic) -> (actions, state)``, used for every group, or a factory ``env -> policy``: built
once per distinct ``share(env.config)`` (default :func:`policy_key`: everything a built-in policy
reads from the env config, i.e. the config without the scenario's maneuver (but with its nominal
speed), slot, noise, dropout, start spread and length; ``share=None``: once per group).  A group's
own ``policy`` (an object, a factory, or a list with one per seed) overrides it for that group.

**Output.**  One :class:`Episodes` per group: per row and follower ``steps`` and ``end_reason``
(:class:`vfl_env.EndReason` codes), and the series named in ``record`` (:data:`RECORD_KEYS`), as
arrays ``(B, T + 1, N, ...)`` (sample 0: the reset) or ``(B, T, N, ...)`` (``action``, ``reward``),
NaN (False for ``visible``) after a follower's end.  ``callback(step)`` gets a :class:`Step` per
group and step (progress bars, rendering); returning True ends the rollout after that step, every
group's horizon T then being that step.  ``steps=K`` runs every group exactly K steps through
the env's autoresets instead (soak tests, videos): nothing masked, ``steps`` and ``end_reason``
then describe each row's first episode.

:func:`agents.common.parallel.run_jobs` runs several ``(policy factory, groups)`` rollouts over
processes, bit-identical to one process, in job order.  (This module is longer than the house's
~400 lines: the loop, its inputs, its result types and their checks are one job.)

>>> from baselines import ObserverLinearPolicy
>>> groups = [Group({"maneuver": m, "max_steps": 20}, seeds=[0, 1]) for m in ("paper", "weave")]
>>> out = rollout(ObserverLinearPolicy.from_env, groups)
>>> out[1]["formation_error"].shape, out[1].steps.ravel().tolist()
((2, 21, 1), [20, 20])
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Group", "Episodes", "Step", "rollout", "policy_key", "RECORD_KEYS", "DEFAULT_RECORD"]

#: series sampled at the reset and after every step (T + 1 samples): the env's info arrays and obs
STATE_KEYS = ("formation_error", "relative_state", "leader_pose", "follower_pose", "leader_velocity",
              "follower_velocity", "visible", "obs")
#: series of the steps (T samples): the actions sent and the rewards
STEP_KEYS = ("action", "reward")
RECORD_KEYS = STATE_KEYS + STEP_KEYS
DEFAULT_RECORD = ("formation_error", "relative_state", "action")
#: WorldConfig fields that describe the scenario, not what a policy is built for (see policy_key)
_SCENARIO_FIELDS = ("maneuver", "desired", "noise_std", "dropout", "max_steps", "start_spread", "render_mode")


@dataclass(frozen=True)
class Group:
    """One env config and its seeds (one row each), see the module docstring.

    ``options``: reset options (``relative_state``, ``leader_pose``) for every row, or a list with
    one dict (or None) per row.  ``policy``: None (the rollout's), a policy, a factory ``env ->
    policy``, or a list with one of those per row.  ``label``: anything, handed back in the result.
    """

    config: Mapping[str, Any]
    seeds: Sequence[int]
    options: Mapping[str, Any] | Sequence[Mapping[str, Any] | None] | None = None
    policy: Any = None
    label: Any = None


@dataclass
class Episodes:
    """The rollout of one :class:`Group`: B rows (seeds) of N followers, T = the group's horizon."""

    label: Any
    seeds: np.ndarray  #: (B,)
    steps: np.ndarray  #: (B, N) steps each follower lasted, its ending step included
    end_reason: np.ndarray  #: (B, N) EndReason codes (TIME_LIMIT at the horizon)
    series: dict[str, np.ndarray]  #: name -> (B, T + 1, N, ...) or (B, T, N, ...)
    dt: float
    zeta: float
    slots: np.ndarray  #: (N, 2) image-plane slots
    parents: np.ndarray  #: (N,) each follower's parent (-1: the leader)
    horizon: int  #: T
    final_state: Any = None  #: these rows' policy state after their last predict (see _Run.state)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.series[key]

    @property
    def t(self) -> np.ndarray:
        """``(T + 1,)`` sample times (s)."""
        return np.arange(self.horizon + 1) * self.dt


@dataclass(frozen=True)
class Step:
    """What ``callback`` gets after group ``group``'s env made step ``k`` (1-based): the env, what its
    ``step`` returned, the actions sent, ``live`` (followers live before the step, ``(B, N)``) and
    ``ended`` (those that ended in it).  ``state``: the policy state of the group's rows (as
    :attr:`Episodes.final_state`; gathered when read, so read it in the callback).  Once per group
    before the first step, ``k = 0``: the reset's ``obs`` and ``info``, every follower live, the rest
    None."""

    group: int
    k: int
    env: Any
    obs: np.ndarray
    reward: np.ndarray | None
    terminated: np.ndarray | None
    truncated: np.ndarray | None
    info: dict[str, Any]
    action: np.ndarray | None
    live: np.ndarray
    ended: np.ndarray | None
    state_of: Callable[[], Any] | None = dataclasses.field(default=None, repr=False)

    @property
    def state(self) -> Any:
        return None if self.state_of is None else self.state_of()


def policy_key(config: Any) -> Hashable:
    """What a policy built from an env with ``config`` (a WorldConfig) may depend on: every field but
    the scenario's (:data:`_SCENARIO_FIELDS`), plus the maneuver's nominal speed (the baselines'
    design speed).  Groups with equal keys share one policy built from a factory."""
    items = [(f.name, getattr(config, f.name)) for f in dataclasses.fields(config)
             if f.init and f.name not in _SCENARIO_FIELDS]
    items.append(("nominal_speed", float(config.maneuver.nominal_speed)))
    return tuple((k, v if _hashable(v) else repr(v)) for k, v in items)


def _hashable(value: Any) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True


def _is_policy(obj: Any) -> bool:
    return callable(getattr(obj, "predict", None)) and not isinstance(obj, type)


# ----------------------------------------------------------------------------- checks
def _check_groups(groups: Any) -> list[Group]:
    if isinstance(groups, Group) or not isinstance(groups, Sequence) or not groups:
        raise ValueError(f"groups must be a non-empty list of Group, got {groups!r}")
    for i, g in enumerate(groups):
        if not isinstance(g, Group):
            raise ValueError(f"groups[{i}] must be a Group, got {type(g).__name__} {g!r}")
        if not isinstance(g.config, Mapping):
            raise ValueError(f"groups[{i}].config must be a dict of env keywords, got {g.config!r}")
        seeds = g.seeds
        if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Sequence) or not seeds or any(
                isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0 for s in seeds):
            raise ValueError(f"groups[{i}].seeds must be a non-empty list of integers >= 0, got {seeds!r}")
        for name, value in (("options", g.options), ("policy", g.policy)):
            if isinstance(value, Sequence) and not isinstance(value, (str, bytes, Mapping)) \
                    and len(value) != len(seeds):
                raise ValueError(f"groups[{i}].{name} as a list needs one entry per seed ({len(seeds)}), "
                                 f"got {len(value)}")
    return list(groups)


def _check_options(record, steps, autoreset, share, batch, callback) -> tuple[str, ...]:
    if isinstance(record, str):
        record = (record,)
    record = tuple(record)
    unknown = [r for r in record if r not in RECORD_KEYS]
    if unknown:
        raise ValueError(f"record must name series among {list(RECORD_KEYS)}, got {unknown}")
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, (int, np.integer))
                              or steps < 1):
        raise ValueError(f"steps must be None (each episode to its end) or an integer >= 1, got {steps!r}")
    if autoreset not in ("next_step", "same_step"):
        raise ValueError(f"autoreset must be 'next_step' or 'same_step', got {autoreset!r}")
    if share is not None and not callable(share):
        raise ValueError(f"share must be None or a callable config -> key, got {share!r}")
    if batch not in ("all", "group"):
        raise ValueError(f"batch must be 'all' (one predict per policy and step) or 'group', got {batch!r}")
    if callback is not None and not callable(callback):
        raise ValueError(f"callback must be None or a callable Step -> None, got {callback!r}")
    return tuple(dict.fromkeys(record))


# ----------------------------------------------------------------------------- envs and policies
def _make_env(i: int, group: Group, autoreset: str):
    from gymnasium.vector import AutoresetMode

    from vfl_env import FollowTheLeaderVectorEnv, FormationVectorEnv

    mode = AutoresetMode.SAME_STEP if autoreset == "same_step" else AutoresetMode.NEXT_STEP
    config = dict(group.config)
    kind = FormationVectorEnv if config.get("n_followers", 1) > 1 else FollowTheLeaderVectorEnv
    try:
        return kind(num_envs=len(group.seeds), autoreset_mode=mode, **config)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"groups[{i}].config {config!r}: {exc}") from exc


def _reset(env: Any, group: Group) -> tuple[np.ndarray, dict]:
    """Every row reset with its seed; per-row options by ``reset_mask`` (rows of one options object
    together)."""
    seeds = [int(s) for s in group.seeds]
    options = group.options
    if options is None or isinstance(options, Mapping):
        return env.reset(seed=seeds, options=None if options is None else dict(options))
    rows: dict[int, tuple[Any, list[int]]] = {}
    for b, opt in enumerate(options):
        rows.setdefault(id(opt), (opt, []))[1].append(b)
    for opt, members in rows.values():
        mask = np.zeros(len(seeds), dtype=bool)
        mask[members] = True
        out = env.reset(seed=seeds, options={**(opt or {}), "reset_mask": mask})
    return out


class _Chunk:
    """One ``predict`` per step: a policy and the rows it serves (segments of groups' flat rows)."""

    def __init__(self, policy: Any):
        self.policy = policy
        self.segments: list[tuple[int, slice, slice]] = []  # (group, rows in group, rows in chunk)
        self.size = 0
        self.state: Any = None
        self.action: np.ndarray | None = None

    def add(self, group: int, rows: slice) -> None:
        n = rows.stop - rows.start
        self.segments.append((group, rows, slice(self.size, self.size + n)))
        self.size += n


def _assign(policy: Any, groups: list[Group], envs: list, share, batch: str) -> list[_Chunk]:
    """The chunks: one per distinct policy object (and group with ``batch="group"``), policies built
    from factories once per (factory, share key)."""
    built: dict[tuple, Any] = {}
    chunks: dict[tuple, _Chunk] = {}

    def resolve(p: Any, i: int) -> Any:
        p = policy if p is None else p
        if p is None:
            raise ValueError(f"groups[{i}] has no policy: give rollout a policy or the group one")
        if _is_policy(p):
            return p
        if not callable(p):
            raise ValueError(f"policy must be an object with predict or a factory env -> policy, got {p!r}")
        key = (id(p), i if share is None else share(envs[i].config))
        if key not in built:
            try:
                made = p(envs[i])
            except Exception as exc:  # the user's factory: name it and the scenario
                raise ValueError(f"the policy factory {_name(p)} raised {_error(exc)} building the policy "
                                 f"for {_scenario(groups[i], envs[i])}") from exc
            if not _is_policy(made):
                raise ValueError(f"the policy factory {p!r} returned {made!r}, which has no predict")
            built[key] = made
        return built[key]

    for i, (g, env) in enumerate(zip(groups, envs)):
        n = getattr(env, "n_followers", 1)
        per_row = g.policy if isinstance(g.policy, Sequence) and not isinstance(g.policy, (str, bytes)) \
            else [g.policy] * len(g.seeds)
        owners = [resolve(p, i) for p in per_row]
        start = 0
        for b in range(1, len(owners) + 1):  # runs of consecutive rows with one policy
            if b == len(owners) or owners[b] is not owners[start]:
                key = (id(owners[start]), i if batch == "group" else None)
                chunk = chunks.setdefault(key, _Chunk(owners[start]))
                chunk.add(i, slice(start * n, b * n))
                start = b
    return list(chunks.values())


# ----------------------------------------------------------------------------- user code's errors
#: the largest leader speed (m/s) and turn rate (rad/s) a user's maneuver may give: the world-coordinate
#: bound (vfl_env.sim.validate.MAX_COORD) per second; past it a rollout stops with the maneuver named
MAX_LEADER_RATE = 1e6


def _name(obj: Any) -> str:
    """A user object as an error names it: its ``name`` or ``label`` if it has one (or the policy it
    wraps, as ``.policy``, has), else its class (or function) with its module."""
    for _ in range(8):
        for attr in ("name", "label"):
            value = getattr(obj, attr, None)
            if isinstance(value, str) and value:
                return repr(value)
        inner = getattr(obj, "policy", None)
        if inner is None or not _is_policy(inner):
            break
        obj = inner
    target = obj if callable(obj) and hasattr(obj, "__qualname__") else type(obj)
    return f"{getattr(target, '__module__', '?')}.{getattr(target, '__qualname__', repr(target))}"


def _error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def _scenario(group: Group, env: Any) -> str:
    """The scenario of a group in one phrase: maneuver, slot(s), noise, its seeds (and its label)."""
    c = env.config
    slots = np.asarray(c.slots).round(6).tolist()
    slot = f"slot {tuple(slots[0])}" if len(slots) == 1 else f"{len(slots)} followers"
    seeds = list(group.seeds)
    shown = seeds if len(seeds) <= 6 else [*seeds[:3], "...", *seeds[-2:]]
    label = "" if group.label is None else f" ({group.label})"
    return (f"maneuver {c.maneuver!r}, {slot}, noise_std {float(c.noise_std):g} px, "
            f"seed{'s' if len(seeds) > 1 else ''} {', '.join(map(str, shown))}{label}")


def _span(run: Any, k: int) -> str:
    dt = float(run.env.config.dt)
    return f"{k * dt:g} s to {(k + 1) * dt:g} s"


def _time(runs: list, chunk: Any, k: int) -> str:
    dts = sorted({float(runs[g].env.config.dt) for g, _, _ in chunk.segments})
    return " / ".join(f"{k * dt:g} s" for dt in dts)


def _check_leader(run: Any, info: dict, k: int) -> None:
    """A user's maneuver must keep the leader's (v, w) within :data:`MAX_LEADER_RATE` (one check of the
    batch per step)."""
    lv = np.asarray(info["leader_velocity"])
    if np.abs(lv).max(initial=0.0) <= MAX_LEADER_RATE:
        return
    flat = lv.reshape(-1, 2)
    bad = int(np.flatnonzero(~(np.abs(flat) <= MAX_LEADER_RATE).all(axis=1))[0])
    raise ValueError(f"step {k + 1} (t = {_span(run, k)}) of {_scenario(run.group, run.env)}: "
                     f"the maneuver gave the leader (v, w) = ({flat[bad, 0]:g}, {flat[bad, 1]:g}); a "
                     f"maneuver's |v| (m/s) and |w| (rad/s) must be at most {MAX_LEADER_RATE:g}")


# ----------------------------------------------------------------------------- the loop
class _Run:
    """One group's env, its live followers and its buffers, in the env's own shapes while running
    (``(B,)`` or ``(B, N)`` per sample, time first)."""

    def __init__(self, env: Any, group: Group, record: tuple[str, ...], horizon: int, first: tuple):
        from vfl_env import FormationVectorEnv

        self.env = env
        self.group = group
        self.user_maneuver = not type(env.config.maneuver).__module__.startswith("vfl_env.") or type(
            env.config.maneuver).__name__ == "FunctionManeuver"
        self.multi = isinstance(env, FormationVectorEnv)
        self.b, self.n = len(group.seeds), env.config.n_followers
        self.shape = (self.b, self.n) if self.multi else (self.b,)
        self.horizon = horizon
        obs, info = first
        self.obs = obs.reshape(self.b * self.n, -1)
        self.live = np.ones(self.shape, dtype=bool)
        self.steps = np.zeros(self.shape, dtype=np.int64)
        self.reason = np.zeros(self.shape, dtype=np.int64)
        self.start = np.ones(self.b * self.n, dtype=bool)  # episode_start of the next predict
        self.prev_done = np.zeros(self.b, dtype=bool)
        self.finished = False
        self.final_state: Any = None
        self.pieces: list[tuple[_Chunk, slice, slice]] = []  # (chunk, rows here, rows there)
        self.buffers: dict[str, np.ndarray] = {}
        for key in record:
            if key in STEP_KEYS:
                tail = (2,) if key == "action" else ()
                self.buffers[key] = np.full((horizon, *self.shape, *tail), np.nan)
                continue
            sample = np.asarray(obs if key == "obs" else info[key])
            # bool stays bool (False after an end), obs keeps its float32, the rest is float64
            dtype = sample.dtype if sample.dtype in (np.bool_, np.float32) else np.dtype(np.float64)
            buf = np.full((horizon + 1, *sample.shape), False if dtype == np.bool_ else np.nan, dtype=dtype)
            buf[0] = sample
            self.buffers[key] = buf

    def step(self, k: int, action: np.ndarray, continuous: bool, next_step: bool) -> tuple:
        """Step ``k`` (0-based) with ``action`` ``(B N, 2)``; returns the env's answer, the followers
        live before the step and those that ended in it."""
        action = action.reshape(*self.shape, 2)
        out = self.env.step(action)
        obs, reward, terminated, truncated, info = out
        for key, buf in self.buffers.items():
            if key == "action":
                buf[k] = action
            elif key == "reward":
                buf[k] = reward
            else:
                buf[k + 1] = obs if key == "obs" else info[key]
        self.obs = obs.reshape(self.b * self.n, -1)
        live = self.live
        ended = live & (terminated | truncated)
        if ended.any():
            self.live = live & ~ended
            self.steps[ended] = k + 1
            self.reason[ended] = info["end_reason"][ended]
        if not continuous and (k == 0 or ended.any()):  # ended rows restart every step (actions ignored)
            self.start = ~self.live.reshape(-1)
        if continuous:  # restarts as the env's autoreset makes them (a copy restarts as a whole)
            done = ~info["agent_mask"].any(axis=1) if self.multi else (terminated | truncated)
            self.start = np.repeat(done | self.prev_done if next_step else done, self.n)
            self.prev_done = done
        self.finished = k + 1 >= self.horizon or not (continuous or self.live.any())
        if self.finished:
            self.steps[self.live] = k + 1
        return out, live, ended

    def result(self, continuous: bool) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """``steps`` and ``end_reason`` ``(B, N)`` and the series ``(B, T(+1), N, ...)``, masked after
        each follower's end."""
        series = {}
        for key, buf in self.buffers.items():
            buf = buf[: self.horizon + (key not in STEP_KEYS)]  # a rollout its callback stopped is shorter
            if not continuous:
                j = np.arange(buf.shape[0]).reshape(-1, *[1] * self.steps.ndim)
                after = j >= self.steps[None] if key in STEP_KEYS else j > self.steps[None]
                buf[after] = False if buf.dtype == np.bool_ else np.nan
            x = np.ascontiguousarray(np.moveaxis(buf, 0, 1))
            series[key] = x if self.multi else x[:, :, None]
        return self.steps.reshape(self.b, self.n), self.reason.reshape(self.b, self.n), series

    def state(self) -> Any:
        """The policy state of these rows: a chunk's own state if the group is all of it, else the
        rows of array states ``(rows, ...)``; None if a state has no rows to take."""
        if len(self.pieces) == 1 and len(self.pieces[0][0].segments) == 1:
            state = self.pieces[0][0].state
            return state.copy() if isinstance(state, np.ndarray) else state
        if all(isinstance(c.state, np.ndarray) and c.state.ndim >= 1 and c.state.shape[0] == c.size
               for c, _, _ in self.pieces):
            return np.concatenate([c.state[at] for c, _, at in self.pieces])
        return None

    def actions(self) -> np.ndarray:
        """This group's actions ``(B N, 2)`` from its chunks' (the chunk's own array if it is all)."""
        if len(self.pieces) == 1 and self.pieces[0][2].stop - self.pieces[0][2].start == self.b * self.n:
            c, _, at = self.pieces[0]
            return c.action[at]
        out = np.empty((self.b * self.n, 2), dtype=np.result_type(*[c.action for c, _, _ in self.pieces]))
        for c, rows, at in self.pieces:
            out[rows] = c.action[at]
        return out


def rollout(policy: Any, groups: Sequence[Group], *, record: Sequence[str] = DEFAULT_RECORD,
            steps: int | None = None, autoreset: str = "next_step",
            share: Callable[[Any], Hashable] | None = policy_key, batch: str = "all",
            deterministic: bool = True, callback: Callable[[Step], None] | None = None) -> list[Episodes]:
    """Run every group in lockstep with one ``predict`` per policy and step; see the module docstring.

    ``policy``: a policy or a factory ``env -> policy`` (None if every group has its own);
    ``record``: the series to keep (:data:`RECORD_KEYS`); ``steps``: None (each episode to its end)
    or a fixed number of steps through autoresets (``autoreset``: the envs' ``"next_step"`` or
    ``"same_step"`` mode); ``share``: which groups share a policy built from a factory
    (:func:`policy_key`; None: none); ``batch``: ``"all"`` or ``"group"`` (one predict per group);
    ``callback``: called with a :class:`Step` after every group's step (True: stop after this step).
    Returns one
    :class:`Episodes` per group, in order.
    """
    groups = _check_groups(groups)
    record = _check_options(record, steps, autoreset, share, batch, callback)
    continuous = steps is not None
    envs: list = []
    try:
        for i, g in enumerate(groups):
            envs.append(_make_env(i, g, autoreset if continuous else "next_step"))
        chunks = _assign(policy, groups, envs, share, batch)
        runs = _start(chunks, groups, envs, record, steps, callback)
        _loop(chunks, runs, continuous, autoreset == "next_step", deterministic, callback)
        out = []
        for g, r in zip(groups, runs):
            steps_, reason, series = r.result(continuous)
            c = r.env.config
            out.append(Episodes(label=g.label, seeds=np.asarray(g.seeds, dtype=np.int64), steps=steps_,
                                end_reason=reason, series=series, dt=float(c.dt), zeta=float(c.zeta),
                                slots=np.array(c.slots, dtype=float), parents=np.array(c.parents),
                                horizon=r.horizon, final_state=r.final_state))
        return out
    finally:
        for env in envs:
            env.close()


def _start(chunks: list[_Chunk], groups: list[Group], envs: list, record: tuple[str, ...], steps: int | None,
           callback: Callable[[Step], None] | None) -> list[_Run]:
    """Reset every env; one :class:`_Run` per group, knowing its pieces of the chunks."""
    runs = []
    for i, (env, g) in enumerate(zip(envs, groups)):
        try:
            obs, info = _reset(env, g)
        except Exception as exc:  # a user's maneuver (drawing its parameters) or start option failed
            raise ValueError(f"the reset of {_scenario(g, env)} failed: {_error(exc)}") from exc
        horizon = steps if steps is not None else getattr(env, "max_cycles", env.config.horizon)
        runs.append(_Run(env, g, record, horizon, (obs, info)))
        if callback is not None:
            r = runs[-1]
            callback(Step(i, 0, env, obs, None, None, None, info, None, r.live.reshape(r.b, r.n), None, None))
    for c in chunks:
        for g, rows, at in c.segments:
            runs[g].pieces.append((c, rows, at))
    for r in runs:
        r.pieces.sort(key=lambda piece: piece[1].start)
    return runs


def _loop(chunks: list[_Chunk], runs: list[_Run], continuous: bool, next_step: bool, deterministic: bool,
          callback: Callable[[Step], None] | None) -> None:
    dims = {}
    for c in chunks:
        dims[id(c)] = {runs[g].obs.shape[1] for g, _, _ in c.segments}
        if len(dims[id(c)]) != 1:
            raise ValueError(f"policy {c.policy!r} serves groups whose observations differ in size "
                             f"{sorted(dims[id(c)])}; give those groups policies of their own")
    k = 0
    while not all(r.finished for r in runs):
        for c in chunks:
            if all(runs[g].finished for g, _, _ in c.segments):
                continue  # nobody to act for; the other chunks do not see it
            if len(c.segments) == 1:
                g, rows, _ = c.segments[0]
                obs, start = runs[g].obs[rows], runs[g].start[rows]
            else:
                obs = np.concatenate([runs[g].obs[rows] for g, rows, _ in c.segments])
                start = np.concatenate([runs[g].start[rows] for g, rows, _ in c.segments])
            try:
                action, c.state = c.policy.predict(obs, state=c.state, episode_start=start,
                                                   deterministic=deterministic)
            except Exception as exc:  # the user's policy: name it, its scenarios, seeds and the time
                if isinstance(exc, ValueError) and str(exc).startswith("policy "):
                    raise  # the protocol checks (agents.policies) name the policy and what it broke
                where = [_scenario(runs[g].group, runs[g].env) for g, _, _ in c.segments]
                more = f" (and {len(where) - 2} more scenarios in the batch)" if len(where) > 2 else ""
                raise ValueError(f"policy {_name(c.policy)} failed in its predict for step {k + 1} "
                                 f"(t = {_time(runs, c, k)}) of {'; '.join(where[:2])}{more}: "
                                 f"{_error(exc)}") from exc
            action = np.asarray(action)
            if action.size != 2 * c.size:
                raise ValueError(f"policy {c.policy!r} returned actions of shape {action.shape} for "
                                 f"observations of shape {obs.shape}; expected ({c.size}, 2)")
            c.action = action.reshape(c.size, 2)
        stop = False
        for i, run in enumerate(runs):
            if run.finished:
                continue
            action = run.actions()
            try:
                out, live, ended = run.step(k, action, continuous, next_step)
            except Exception as exc:  # a user's maneuver (or a policy's actions) failed inside the env
                raise ValueError(f"step {k + 1} (t = {_span(run, k)}) of {_scenario(run.group, run.env)} "
                                 f"failed: {_error(exc)}") from exc
            if run.user_maneuver:
                _check_leader(run, out[4], k)
            if run.finished:  # its state after its last predict, before its rows restart
                run.final_state = run.state()
            if callback is not None:
                stop |= callback(Step(i, k + 1, run.env, *out, action=action, live=live.reshape(run.b, run.n),
                                      ended=ended.reshape(run.b, run.n), state_of=run.state)) is True
        if stop:  # the callback ended the rollout: every group after this step
            for run in runs:
                if not run.finished:
                    run.finished, run.horizon = True, k + 1
                    run.steps[run.live] = k + 1
                    run.final_state = run.state()
        k += 1
