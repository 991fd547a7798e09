"""The single-follower Gymnasium env ``vfl_env/FollowTheLeader-v1``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from vfl_env.envs.limits import make_limit
from vfl_env.envs.spaces import action_space, observation_space
from vfl_env.sim.actions import check_action
from vfl_env.sim.config import make_config, with_episode_limit
from vfl_env.sim.end_reason import TERMINATING, EndReason
from vfl_env.sim.noise import stream_seed
from vfl_env.sim.validate import ResetNeeded, check_seed
from vfl_env.sim.world import NonFiniteActions, World, observation_names, reset_options

_TIME_LIMIT = EndReason.TIME_LIMIT  # read once: an Enum member lookup costs ~0.2 us per step


class FollowTheLeaderEnv(gym.Env):
    r"""One unicycle follower keeps a formation slot behind a scripted leader, seeing it only
    through an omnidirectional (central panoramic) camera.

    ## Description

    The leader drives a maneuver (``maneuver``); the follower's camera, ``delta`` ahead of its
    axle at height ``zeta``, sees the leader's two ground markers (its axle, and one
    ``marker_baseline`` ahead).  The raw panoramic image (eq. 1 of Cowan et al., IROS 2003) gets
    Gaussian pixel noise (``noise_std``) and dropout, and is unwarped to the ground image plane,
    where the leader's position ``p`` and orientation ``phi`` follow the corrected eq. 19 (see
    ``docs/errata.md``).  The task: keep ``p`` at the desired slot ``p* = desired``.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: ``a = (a_v, a_w)`` commands ``v = a_v v_max`` (m/s) and
    ``w = a_w w_max`` (rad/s), held over ``dt`` (:func:`vfl_env.action_to_velocity`, and its inverse
    :func:`vfl_env.velocity_to_action` for controllers in physical units).  Actions outside the
    box are clipped to it (the actuators saturate); NaN, inf or a wrong shape raise ``ValueError``.

    ## Observation Space

    ``Box(float32)``; the entries depend on ``sensing`` and ``leader_velocity``
    (``env.unwrapped.observation_names`` lists them):

    ======================  ===========================  ==========================================  ========
    entries                 when                         meaning                                     bound
    ======================  ===========================  ==========================================  ========
    ``p1, p2``              ``sensing`` pose, position   leader's axle in the unwarped image plane   100 r_max
    ``phi``                 ``sensing="pose"``           image orientation of the marker pair (rad)  pi
    ``u_axle .. v_front``   ``sensing="panoramic"``      raw image of both markers (calibrated)      < 1/xi
    ``v_leader, w_leader``  ``leader_velocity="known"``  the leader's command (v, w), clipped        10 x max
    ``p1_star, p2_star``    always                       the desired slot                            r_max
    ======================  ===========================  ==========================================  ========

    Image-plane units are ground metres divided by ``zeta`` (metres for the default ``zeta = 1``).
    A marker that drops out keeps its last measurement.

    ## Rewards

    ``exp(-e / error_scale) - effort_weight * |a|^2`` with ``e = |p - p*|``, the exact image-plane
    formation error (not the noisy measurement), so each step earns at most 1.

    ## Starting State

    The leader at the origin heading along +x; the follower at its slot plus a uniform offset of
    half-width ``start_spread`` in (x1, x2, x3).  ``reset(options=...)`` accepts
    ``{"relative_state": (x1, x2, x3)}`` (exact start, metres and radians),
    ``{"leader_pose": (x, y, theta)}`` and ``{"params": p}``: the maneuver's per-episode parameters,
    shape ``(maneuver.n_params,)``, instead of the episode's draw (e.g. one ``RandomManeuver``
    path for every seed; the start offsets and the noise are still the seed's).  A bad value
    raises ``ValueError`` naming the option.

    Randomness is counter-based: ``reset(seed=s)`` gives the env the stream key ``seed_key(s)``
    (:mod:`vfl_env.sim.noise`), and episode ``e`` of that stream (0 for the seeded reset, then 1,
    2, ... for each ``reset()`` without a seed) draws its start, the maneuver's parameters and its
    noise key from ``hash(key, e)`` (see :mod:`vfl_env.sim.world`).  An unseeded first reset draws
    a random key.  Any integer seed >= 0 is taken whole: one past 64 bits is hashed into the key
    (``seed_key(stream_seed(s))``), never wrapped onto a small seed.

    ## Episode End

    Terminates on collision (``|p| < r_min``) or loss of sight (``|p| > r_max``); truncates after
    ``max_steps`` steps (default 30 s of simulated time; ``gym.make(id, max_episode_steps=K)`` and
    ``make_vec`` in every mode set ``max_steps = K``, and a ``max_steps`` that disagrees is a
    ``ValueError``: one episode length, see :mod:`vfl_env.envs.limits`).  ``info["end_reason"]``
    says which, as
    an integer code of :class:`vfl_env.EndReason` (``EndReason(code).name`` is its name):

    ====  ===============  ==============================================
    code  name             meaning
    ====  ===============  ==============================================
    0     ``NONE``         the episode goes on
    1     ``COLLISION``    ``|p| < r_min`` (terminated)
    2     ``LOST_SIGHT``   ``|p| > r_max`` (terminated)
    3     ``PARENT_LOST``  multi-agent only: the parent ended (terminated)
    4     ``TIME_LIMIT``   ``max_steps`` reached (truncated)
    ====  ===============  ==============================================

    ## Info

    Ground truth every step, for metrics and tests, never for policies: ``leader_pose``,
    ``follower_pose`` (world x, y, theta of the axles), ``leader_velocity`` and ``follower_velocity``
    (the (v, w) held over the step just taken), ``relative_state`` (exact x1, x2, x3 of eq. 19, in
    metres), ``formation_error`` (``e``), ``visible`` (both markers seen this step), ``end_reason``
    (an int, see above); with ``calibration_error > 0`` also ``true_camera``, the episode's true
    ``(xi, zeta, delta, marker_baseline, focal_px)``.  Every value is a number or a fresh numpy array
    (no strings), so TorchRL, RLlib and SB3 can carry it.

    ## Reality gap

    Each off by default (the streams above unchanged, bit for bit); exact semantics in
    ``docs/model.md``:

    * ``latency_steps=L``, ``latency_jitter=J``: the camera part of the observation (``p1 .. phi`` or
      the raw coordinates) is made from a frame taken ``L`` (to ``L + J``, the newest that has
      arrived) steps earlier; the first ``L`` steps see the reset frame.  The slot and the
      ``leader_velocity="known"`` channel are not delayed.
    * ``actuator_tau=(tau_v, tau_w)``: the applied (v, w) follows the command through a first-order
      lag, exact over ``dt``; ``accel_max=(a_v, a_w)``: slew limits on it, after the lag.  Both
      start from 0 at every reset.  ``slip_std=(sigma_v, sigma_w)``: the robot moves with
      ``v (1 + n_v)``, ``w (1 + n_w)``, ``n ~ N(0, sigma^2)`` per step.  ``info["follower_velocity"]``
      is what the robot did (lagged, limited, slipped); the reward's effort is the command's.
    * ``calibration_error=e``: per episode the true ``xi``, ``zeta``, ``focal_px``, ``delta`` and
      ``marker_baseline`` are drawn within ``+-e`` of the config (xi clipped into [0, 1]); the image
      is the true camera's, unwarped with the nominal ``xi``; ``env.unwrapped.config`` and the
      ground truth (error, reward, endings) stay nominal.

    ## Arguments

    Every field of :class:`vfl_env.sim.WorldConfig` (defaults there), e.g.
    ``gym.make("vfl_env/FollowTheLeader-v1", maneuver="weave", noise_std=1.0)``.  The validated
    config is ``env.unwrapped.config``.

    >>> import gymnasium as gym, vfl_env
    >>> env = gym.make("vfl_env/FollowTheLeader-v1", maneuver="paper", dt=0.05)
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.unwrapped.observation_names
    ((5,), ('p1', 'p2', 'phi', 'p1_star', 'p2_star'))
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> sorted(info)[:3]
    ['end_reason', 'follower_pose', 'follower_velocity']

    ## Version History

    * v1: counter-based starts and a leaner noise stream, same distributions; observations for a
      given seed differ from v0.  ``info["end_reason"]`` is an integer :class:`vfl_env.EndReason`
      code (v0: a string).  Later in v1: the reality-gap keywords, off by default (with them off,
      every stream is unchanged).
    * v0: initial release.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 20}
    _spec = None
    _renderer = None  # made by the first render() (vfl_env.render is imported only then)

    def __init__(self, **config: Any):
        if config.get("n_followers", 1) != 1:
            raise ValueError(
                f"n_followers must be 1 for FollowTheLeader-v1, got {config['n_followers']!r}; "
                "use vfl_env.formation_v1.parallel_env for several followers"
            )
        self.config = make_config(**config)
        self.render_mode = self.config.render_mode
        self.observation_space = observation_space(self.config)
        self.action_space = action_space()
        self.observation_names = observation_names(self.config)
        self.world = World(self.config, batch=1)
        self._row = np.zeros(1, dtype=np.int64)
        self._action = self.world.action[0, 0]
        self._ended = -1  # -1 never reset, 0 running, else the EndReason code of the ending step

    @property
    def spec(self):
        return self._spec

    @spec.setter
    def spec(self, value) -> None:
        # gym.make assigns the spec right after building the env: the moment to adopt its
        # max_episode_steps, which gymnasium gives only to the TimeLimit wrapper (vfl_env.envs.limits)
        self._spec = value
        limit = make_limit()
        if limit is not None and limit != self.config.horizon:
            kwargs = {**self.config.as_kwargs(), "max_steps": self.config.max_steps}
            self.config = make_config(**with_episode_limit(kwargs, max_episode_steps=limit))
            self.world = World(self.config, batch=1)
            self._action = self.world.action[0, 0]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seed = check_seed(seed)
        super().reset(seed=seed)
        self.world.seed(self._row, (stream_seed(seed),), self.np_random)
        self.world.reset(self._row, **reset_options(options))
        self._ended = 0
        if self.render_mode == "human":
            self.render()
        return self.world.obs[0, 0].copy(), self.world.info()

    def step(self, action):
        if self._ended:
            raise ResetNeeded(_ended_message(self._ended))
        if type(action) is np.ndarray and action.shape == (2,) and action.dtype.kind == "f":
            self._action[:] = action
        else:
            self._action[:] = check_action(action, (2,))
        world = self.world
        try:
            world.step()
        except NonFiniteActions:  # a maneuver's own error passes through
            raise ValueError(f"action must be finite (no NaN or inf), got {action!r}") from None
        reason = int(world.reason[0, 0])
        self._ended = reason
        info = self.world.info()
        if self.render_mode == "human":
            self.render()
        terminated, truncated = reason in TERMINATING, reason == _TIME_LIMIT
        return world.obs[0, 0].copy(), float(world.reward[0, 0]), terminated, truncated, info

    def render(self):
        """``"rgb_array"``: a ``(480, 640, 3)`` uint8 frame (the world seen from above, and the
        follower's raw panoramic image); ``"human"``: that frame in a pygame window, returns None."""
        from vfl_env.render import render_env

        return render_env(self)

    def close(self):
        if self._renderer is not None:
            from vfl_env.render import close_env

            close_env(self)



def _ended_message(code: int) -> str:
    if code < 0:
        return "FollowTheLeaderEnv.step() called before reset(): call reset() first"
    return (f"FollowTheLeaderEnv.step() called after the episode ended (end_reason={code}, "
            f"{EndReason(code).name}): call reset() to start the next one")
