"""``vfl tune``: the baselines' design settings chosen by a reproducible search (:mod:`.tune`)."""
