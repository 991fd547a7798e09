"""One episode length per env: the config's ``horizon``, whatever name a client gives it.

Gymnasium's ``gym.make(id, max_episode_steps=K)`` (and ``make_vec`` in ``sync`` / ``async`` mode,
which call it per env) wraps the env in a ``TimeLimit`` of K but never tells the env; an env that
truncates at its own horizon would then end at the horizon when K is longer, without a word.
:func:`make_limit` reads K from the ``gym.make`` call that is building the env (the env learns
of it when ``gym.make`` assigns its ``spec``), so the single env adopts it as ``max_steps`` (or
refuses a ``max_steps`` that disagrees).  ``vector_entry_point`` passes ``max_episode_steps`` as a
keyword, and PettingZoo's ``max_cycles`` is a keyword and a mutable attribute: :class:`MaxCycles`.
"""

from __future__ import annotations

import sys

from vfl_env.sim.config import with_episode_limit

__all__ = ["MaxCycles", "make_limit"]


def make_limit(depth: int = 4) -> int | None:
    """The ``max_episode_steps`` given to the ``gymnasium.make`` call up the stack (None if none).

    Only a frame running ``gymnasium.envs.registration.make`` is read, within ``depth`` frames of
    the caller; ``-1`` (Gymnasium's "no TimeLimit") counts as none.
    """
    from gymnasium.envs import registration

    code = registration.make.__code__
    frame = sys._getframe(1)
    for _ in range(depth):
        frame = frame.f_back
        if frame is None:
            return None
        if frame.f_code is code:
            value = frame.f_locals.get("max_episode_steps")
            return None if value is None or value == -1 else value
    return None


class MaxCycles:
    """PettingZoo's ``max_cycles`` as a view of ``config.horizon``: setting it (as PettingZoo's
    ``parallel_api_test`` does) replaces the config's ``max_steps``, so the two always agree."""

    @property
    def max_cycles(self) -> int:
        return self.config.horizon

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        with_episode_limit({}, max_cycles=value)  # the check: an integer >= 1
        if int(value) != self.config.horizon:
            self.config = self.config.replace(max_steps=int(value))
