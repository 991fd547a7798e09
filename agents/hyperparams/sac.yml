# SAC hyperparameters, in RL Zoo's form (see ppo.yml), one entry per env id.

vfl_env/FollowTheLeader-v1:
  # the env-step budget of the algorithm comparison (docs/learning: ppo, sac and td3 sets at 606,208 steps)
  n_timesteps: 606208
  policy: MlpPolicy
  n_envs: 8
  env_wrapper:
    - agents.policies.wrappers.HistoryObservation: {length: 4}
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: !!float 7.3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[128, 128])"

vfl_env/formation_v1:
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  n_envs: 4
  env_wrapper:
    - agents.policies.wrappers.HistoryObservation: {length: 4}
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: !!float 7.3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[128, 128])"
