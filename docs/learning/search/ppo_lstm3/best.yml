# vfl search: best of 3 trials of 303104 env steps (ppo_lstm, seed 0): trial 2, validation score 0.0660, lost 2
# vfl search --algo ppo_lstm --trials 12 --steps 303104 --seeds-per-trial 3 --startup 5 --seed 0 --out /work/runs/search/ppo_lstm3
vfl_train:
  vfl_env/FollowTheLeader-v1:
    scenarios: {envs_per_group: 2, redraw_every: 3}
    precision_weight: 0.0
vfl_env/FollowTheLeader-v1:
  n_timesteps: 303104
  policy: MlpLstmPolicy
  n_envs: 32
  env_wrapper:
  - agents.policies.wrappers.FeatureObservation: {features: slot_error}
  - agents.policies.wrappers.HistoryObservation: {length: 1}
  vec_env_wrapper:
  - agents.training.shaping.VecRewardShaping: {action_rate_weight: 0.005, failure_penalty: 25.0}
  normalize: dict(norm_obs=True, norm_reward=True)
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_0.000974
  clip_range: 0.3
  ent_coef: 0.0001
  max_grad_norm: 0.5
  policy_kwargs: dict(net_arch=[128, 128], activation_fn=nn.Tanh, log_std_init=-1.0,
    lstm_hidden_size=64, enable_critic_lstm=True)
vfl_env/formation_v1:
  n_timesteps: 1000000.0
  policy: MlpLstmPolicy
  n_envs: 8
  env_wrapper:
  - agents.policies.wrappers.HistoryObservation: {length: 1}
  normalize: dict(norm_obs=True, norm_reward=True)
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0,
    lstm_hidden_size=64)
