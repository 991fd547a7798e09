# RecurrentPPO (sb3-contrib, MlpLstmPolicy) hyperparameters in RL Zoo's form (see ppo.yml), one entry per
# env id; RL Zoo's name for the algorithm is ppo_lstm:
#   python -m rl_zoo3.train --algo ppo_lstm --env vfl_env/FollowTheLeader-v1 --gym-packages vfl_env \
#       --conf-file agents/hyperparams/ppo_lstm.yml
# The single-follower entry: the shipped PPO recipe (features, shaping, normalisation) with an LSTM of 64 in
# place of the 4-step history (the input is the current observation and the last action), and the eight
# settings of the best trial (trial 2) of vfl search's RecurrentPPO study (docs/learning/search/ppo_lstm3:
# three training seeds per trial at 303,104 steps, the training distribution only); adopted because its
# five training seeds at the comparison budget (the ppo-lstm-search3 set of docs/learning) have a median
# validation score below the unsearched entry's (the ppo-lstm set: n_steps 128, batch 1024, 5 epochs,
# gamma 0.98, lin_3e-4, clip 0.2, no entropy bonus). The formation entry is not searched.

vfl_train:
  vfl_env/FollowTheLeader-v1:
    # 16 groups of 2 envs, each group one scenario of agents.benchmark.distribution, re-drawn every 3 rollouts
    scenarios: {envs_per_group: 2, redraw_every: 3}

vfl_env/FollowTheLeader-v1:
  # the env-step budget of the algorithm comparison (docs/learning: sac and td3 sets at 606,208 steps)
  n_timesteps: 606208
  policy: MlpLstmPolicy
  n_envs: 32
  env_wrapper:
    - agents.policies.wrappers.FeatureObservation: {features: slot_error}  # p - p*, |p| - |p*|, bearing error
    - agents.policies.wrappers.HistoryObservation: {length: 1}  # the observation and the last action
  vec_env_wrapper:
    # reward -= 0.005 |da/dt|^2 (s^2), and -= 25 when an episode ends in collision or loss of sight
    - agents.training.shaping.VecRewardShaping: {action_rate_weight: 0.005, failure_penalty: 25.0}
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_0.000974
  clip_range: 0.3
  ent_coef: 0.0001
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[128, 128], activation_fn=nn.Tanh, log_std_init=-1.0, lstm_hidden_size=64, enable_critic_lstm=True)"

vfl_env/formation_v1:
  n_timesteps: !!float 1e6
  policy: MlpLstmPolicy
  n_envs: 8            # copies; each holds n_followers slots
  env_wrapper:
    - agents.policies.wrappers.HistoryObservation: {length: 1}
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0, lstm_hidden_size=64)"
