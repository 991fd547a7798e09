# vfl search: best of 5 trials of 303104 env steps (td3, seed 0): trial 6, validation score 0.0982, lost 4
# vfl search --algo td3 --trials 12 --steps 303104 --seeds-per-trial 3 --startup 5 --seed 0 --out /work/runs/search/td3_3
vfl_train:
  vfl_env/FollowTheLeader-v1: {precision_weight: 1.0}
vfl_env/FollowTheLeader-v1:
  n_timesteps: 303104
  policy: MlpPolicy
  n_envs: 8
  env_wrapper:
  - agents.policies.wrappers.HistoryObservation: {length: 4}
  normalize: dict(norm_obs=True, norm_reward=False)
  learning_rate: 0.000599
  buffer_size: 300000
  batch_size: 512
  learning_starts: 2000
  gamma: 0.95
  train_freq: 1
  gradient_steps: 2
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: dict(net_arch=[128, 128])
  tau: 0.01
vfl_env/formation_v1:
  n_timesteps: 200000.0
  policy: MlpPolicy
  n_envs: 4
  env_wrapper:
  - agents.policies.wrappers.HistoryObservation: {length: 4}
  normalize: dict(norm_obs=True, norm_reward=False)
  learning_rate: 0.001
  buffer_size: 300000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  train_freq: 1
  gradient_steps: 2
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: dict(net_arch=[128, 128])
