"""Training followers: ``vfl train`` with Stable-Baselines3 (:mod:`.train`; checkpoints, vec-env
adapters, the scenario env, reward shaping, RL Zoo files, the held-out score) and with Ray RLlib
(:mod:`.rllib`), and the BenchMARL task (:mod:`.benchmarl_task`)."""
