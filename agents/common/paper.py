"""The paper's Sec. V setup (Cowan et al., IROS 2003), named once for every job of ``agents`` that runs it.

``vfl reproduce`` (:mod:`agents.cli.reproduce`), the claims (:mod:`agents.paper.claims`), the
benchmark's held-out slots (:mod:`agents.benchmark.distribution`) and the tools' formations use
these names, never the numbers.  Where the simulator defines a value, it is read from there:

- :data:`PAPER_SLOT`: the desired image-plane slot ``(x1*, x2*) = (1.5, 1.0)``, the env default
  (:data:`vfl_env.sim.formation.DEFAULT_SLOT`);
- :data:`PAPER_TURN`: ``[t0, t1) = [10, 15)`` s, when the ``paper`` leader turns ("at t = 10 the
  leader executes a simple maneuver, rotating ... for 5 seconds"; :class:`vfl_env.sim.maneuvers.Paper`);
- :data:`SEC5_SECONDS`: 30 s, the length of the run of Fig. 3;
- :data:`SEC5_DT`: 0.01 s, the control period of our Sec. V runs (the paper gives none);
- :data:`SETTLE_TIME`: 5 s, the start-up transient left out of the peaks after it;
- :data:`CONVERGED`: 0.05 m, the image error within which a follower counts as at its slot
  (Sec. V's settling time, the domain of attraction's success).

>>> PAPER_SLOT, PAPER_TURN, SEC5_SECONDS, SEC5_DT
((1.5, 1.0), (10.0, 15.0), 30.0, 0.01)
"""

from __future__ import annotations

from vfl_env.sim.formation import DEFAULT_SLOT
from vfl_env.sim.maneuvers import Paper

__all__ = ["PAPER_SLOT", "PAPER_TURN", "SEC5_SECONDS", "SEC5_DT", "SETTLE_TIME", "CONVERGED"]

PAPER_SLOT: tuple[float, float] = tuple(float(v) for v in DEFAULT_SLOT)
PAPER_TURN: tuple[float, float] = (float(Paper().turn_start), float(Paper().turn_end))
SEC5_SECONDS = 30.0
SEC5_DT = 0.01
SETTLE_TIME = 5.0
CONVERGED = 0.05
