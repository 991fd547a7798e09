# vfl search: best of 11 trials of 606208 env steps (ppo, seed 0): trial 0, validation score 0.0602, lost 2
# vfl search --algo ppo --trials 16 --steps 606208 --startup 5 --seed 0 --out /work/runs/search/ppo
vfl_train:
  vfl_env/FollowTheLeader-v1:
    scenarios: {envs_per_group: 4, redraw_every: 3}
    precision_weight: 1.0
vfl_env/FollowTheLeader-v1:
  n_timesteps: 606208
  policy: MlpPolicy
  n_envs: 64
  env_wrapper:
  - agents.policies.wrappers.FeatureObservation: {features: slot_error}
  - agents.policies.wrappers.HistoryObservation: {length: 4}
  vec_env_wrapper:
  - agents.training.shaping.VecRewardShaping: {action_rate_weight: 0.005, failure_penalty: 25.0}
  normalize: dict(norm_obs=True, norm_reward=True)
  n_steps: 256
  batch_size: 2048
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.98
  learning_rate: 0.000354
  clip_range: 0.3
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: dict(net_arch=[128, 128], activation_fn=nn.Tanh, log_std_init=-1.0)
vfl_env/formation_v1:
  n_timesteps: 1000000.0
  policy: MlpPolicy
  n_envs: 8
  env_wrapper:
  - agents.policies.wrappers.HistoryObservation: {length: 4}
  normalize: dict(norm_obs=True, norm_reward=True)
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0)
