"""What the two batched env kinds share: argument checks, seeded partial resets, SAME_STEP endings.

:class:`~vfl_env.envs.vector.FollowTheLeaderVectorEnv` (B envs of one follower) and
:class:`~vfl_env.envs.formation_vector.FormationVectorEnv` (B copies of N followers) differ only in
the shape of a row; both call these, so their reset and autoreset rules cannot drift apart.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from vfl_env.sim.noise import stream_seed
from vfl_env.sim.validate import check_agents, check_options, check_seeds
from vfl_env.sim.world import RESET_OPTIONS, World, reset_options

__all__ = ["check_batch", "check_autoreset_mode", "check_render_env_index", "reset_rows", "vector_info",
           "same_step_finals"]


def check_batch(num_envs: Any, n_followers: Any) -> int:
    """``num_envs`` as an int >= 1, checked (with the world-size limit) before anything is allocated."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    check_agents(n_followers, num_envs)
    return int(num_envs)


def check_autoreset_mode(autoreset_mode: Any) -> AutoresetMode:
    """``NEXT_STEP`` or ``SAME_STEP`` (as the enum or its value); DISABLED is refused."""
    try:
        mode = AutoresetMode(autoreset_mode)
    except ValueError as exc:
        raise ValueError(
            f"autoreset_mode must be AutoresetMode.NEXT_STEP or SAME_STEP, got {autoreset_mode!r}"
        ) from exc
    if mode == AutoresetMode.DISABLED:
        raise ValueError("autoreset_mode must be NEXT_STEP or SAME_STEP, got DISABLED")
    return mode


def check_render_env_index(index: Any, num_envs: int, what: str = "an env") -> int | None:
    """None (render every row) or a row index in ``0..num_envs - 1``."""
    if index is not None and (isinstance(index, bool) or not isinstance(index, (int, np.integer))
                              or not 0 <= index < num_envs):
        raise ValueError(f"render_env_index must be None or {what} index in 0..{num_envs - 1}, "
                         f"got {index!r}")
    return index


def reset_rows(world: World, np_random: np.random.Generator, seed: Any, options: Any) -> np.ndarray:
    """Seed and reset the rows ``options["reset_mask"]`` selects (all by default); returns them.

    ``seed``: None (each row's stream goes on to its next episode, as Gymnasium envs do), an int
    (row i gets ``seed + i``) or one seed per row.  The other options are the single env's.
    """
    num_envs = world.batch
    seeds = check_seeds(seed, num_envs)
    options = dict(check_options(options, RESET_OPTIONS + ("reset_mask",)))
    mask = options.pop("reset_mask", None)
    if mask is None:
        mask = np.ones(num_envs, dtype=bool)
    else:
        mask = np.asarray(mask)
        if mask.shape != (num_envs,) or mask.dtype != np.bool_ or not mask.any():
            raise ValueError(
                f"options['reset_mask'] must be a bool array of shape ({num_envs},) with a "
                f"True entry, got {mask!r}"
            )
    rows = np.flatnonzero(mask)
    world.seed(rows, [stream_seed(seeds[i]) for i in rows], np_random)
    world.reset(rows, **reset_options(options or None))
    return rows


def vector_info(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Batched info arrays (fresh, leading axis B) with Gymnasium's ``_key`` masks (all True)."""
    out: dict[str, np.ndarray] = {}
    n = len(next(iter(arrays.values())))
    masks = np.ones((len(arrays), n), dtype=bool)  # one allocation, a row each
    for (k, v), mask in zip(arrays.items(), masks):
        out[k] = v
        out["_" + k] = mask
    return out


def same_step_finals(obs: np.ndarray, infos: dict[str, np.ndarray], done: np.ndarray,
                     restart: Callable[[np.ndarray], tuple[np.ndarray, dict[str, np.ndarray]]]) -> None:
    """SAME_STEP autoreset of the rows in ``done``, in place: the ending observations and infos go to
    ``final_obs`` / ``final_info`` (with their ``_`` masks), then ``restart(rows)`` resets those rows
    and returns the fresh ``(obs, infos)`` whose rows replace them."""
    rows = np.flatnonzero(done)
    final_obs = np.full(len(done), None, dtype=object)
    for i in rows:
        final_obs[i] = obs[i].copy()
    final_info = {}
    for k, v in infos.items():
        if not k.startswith("_"):
            final_info[k], final_info["_" + k] = v.copy(), done.copy()
    fresh_obs, fresh = restart(rows)
    for k in infos:
        if not k.startswith("_"):
            infos[k][rows] = fresh[k][rows]
    infos.update(final_obs=final_obs, _final_obs=done.copy(), final_info=final_info,
                 _final_info=done.copy())
    obs[rows] = fresh_obs[rows]
