"""Training, evaluation and the ``vfl`` command line (imports baselines and vfl_env)."""
