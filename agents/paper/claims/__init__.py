"""The paper's claims, measured (issue #3): each a pure function returning records (lists of
dicts), a markdown page and a figure, run by ``vfl reproduce``.

======================  =========================================================================
module                  claim
======================  =========================================================================
``string_stability``    a chain of followers does not amplify errors (Sec. IV-A)
``lfs``                 the error bound grows with the leader's input; feed-forward converges
``attraction``          the linear controller has a large domain of attraction (Sec. V)
``sensitivity``         pixel noise and the sampling period (no claim in the paper; measured)
======================  =========================================================================

``rollout`` runs many envs as one batch (one policy instance for all of them), ``plots`` draws,
``report`` formats tables, ``run`` ties them together for the command line.
"""

from agents.paper.claims.rollout import CONTROLLERS, Group, Mixture, Rollout, simulate, slot_error
from agents.paper.claims.run import CLAIMS, overview, run_claims, settings_for

__all__ = ["CONTROLLERS", "Group", "Mixture", "Rollout", "simulate", "slot_error", "CLAIMS",
           "overview", "run_claims", "settings_for"]
