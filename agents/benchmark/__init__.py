"""The benchmark behind ``vfl evaluate``: the harness (:mod:`.harness`), its results, tables and JSON
(:mod:`.results`), figures (:mod:`.plots`), per-episode metrics (:mod:`.metrics`) and the split of
scenarios into training and held-out ones that every learner and tuner shares (:mod:`.distribution`)."""
