# PPO hyperparameters, RL-Zoo style: one entry per env id.
# Keys beyond the algorithm's keyword arguments: n_timesteps, policy, n_envs, normalize (true, false,
# or VecNormalize keywords), history (frames of observation + action history the policy sees), and for
# the single follower scenarios (agents.scenario_env), features (agents.features), action_rate_weight
# and failure_penalty (agents.shaping).
# Schedules: "lin_<x>" decays linearly from x to 0.  policy_kwargs.activation_fn: tanh, relu, elu.

vfl_env/FollowTheLeader-v0:
  # 6e5 (74 rollouts): the same run continued to 2e6 got worse on the held-out set (model card)
  n_timesteps: !!float 6e5
  policy: MlpPolicy
  n_envs: 64
  # 16 groups of 4 envs, each group one scenario of agents.distribution, re-drawn every 3 rollouts
  scenarios: {envs_per_group: 4, redraw_every: 3}
  features: slot_error          # append p - p*, |p| - |p*| and the bearing error (agents.features)
  action_rate_weight: 0.005     # reward -= w |da/dt|^2 (agents.shaping), s^2
  failure_penalty: 25.0         # reward -= 25 when an episode ends in collision or loss of sight
  history: 4
  normalize: {norm_obs: true, norm_reward: true}
  n_steps: 128
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: tanh
    log_std_init: -1.0

vfl_env/formation_v0:
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  n_envs: 8            # copies; each holds n_followers slots
  history: 4
  normalize: {norm_obs: true, norm_reward: true}
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
    log_std_init: -1.0
