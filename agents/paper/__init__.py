"""The paper's studies, on the scripted baselines: its claims measured (:mod:`.claims`, run by
``vfl reproduce``) and the measurements behind ``docs/baselines.md`` (:mod:`.baseline_report`)."""
