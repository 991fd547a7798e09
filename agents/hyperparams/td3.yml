# TD3 hyperparameters, in RL Zoo's form (see ppo.yml), one entry per env id.
# The single-follower entry takes the six settings of the best trial so far (trial 6, of 5 complete) of
# vfl search's TD3 study (docs/learning/search/td3_3: three training seeds per trial at 303,104 steps,
# the training distribution only): learning rate, batch size, gamma, tau, exploration noise and the
# precision reward; adopted because its five training seeds at the comparison budget (the td3-search3
# set of docs/learning) have a median validation score below the unsearched entry's (the td3 set:
# learning rate 1e-3, batch 256, gamma 0.98, tau 0.005, no precision reward). The formation entry is
# not searched.

vfl_train:
  vfl_env/FollowTheLeader-v1: {precision_weight: 1.0}

vfl_env/FollowTheLeader-v1:
  # the env-step budget of the algorithm comparison (docs/learning: ppo, sac and td3 sets at 606,208 steps)
  n_timesteps: 606208
  policy: MlpPolicy
  n_envs: 8
  env_wrapper:
    - agents.policies.wrappers.HistoryObservation: {length: 4}
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: !!float 5.99e-4
  buffer_size: 300000
  batch_size: 512
  learning_starts: 2000
  gamma: 0.95
  train_freq: 1
  gradient_steps: 2
  noise_type: normal     # Gaussian exploration noise on the normalised action
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[128, 128])"
  tau: 0.01

vfl_env/formation_v1:
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  n_envs: 4
  env_wrapper:
    - agents.policies.wrappers.HistoryObservation: {length: 4}
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  train_freq: 1
  gradient_steps: 2
  noise_type: normal     # Gaussian exploration noise on the normalised action
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[128, 128])"
