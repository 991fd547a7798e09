# The RLlib backend's PPO settings (vfl train --backend rllib; agents/training/rllib/train.py reads this
# entry), in the zoo form of ppo.yml.  They are the formation entry ppo.yml had before its formation
# entry took the single follower's recipe (features, shaping, the linear decay), which the RLlib backend
# does not build; docs/rllib.md and its timings are measured with these.
vfl_env/formation_v1:
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  n_envs: 8            # copies; each holds n_followers slots
  env_wrapper:
    - agents.policies.wrappers.HistoryObservation: {length: 4}
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0)"
