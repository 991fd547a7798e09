"""Training followers: ``vfl train`` with Stable-Baselines3 (:mod:`.train` runs :mod:`.args`, the
settings and their checks, :mod:`.build`, the envs, model and callbacks, and :mod:`.resume`, the run
folder and its checkpoints; beside them the checkpoint files, vec-env adapters, the scenario env,
reward shaping, RL Zoo files and the held-out score) and with Ray RLlib (:mod:`.rllib`), and the
BenchMARL task (:mod:`.benchmarl_task`)."""
