# PPO hyperparameters in RL Zoo's form, one entry per env id; read as they are by
#   python -m rl_zoo3.train --algo ppo --env vfl_env/FollowTheLeader-v1 --gym-packages vfl_env \
#       --conf-file agents/hyperparams/ppo.yml
# and by vfl train (agents.training.zoo.read_entry).  Zoo keys: n_timesteps, policy, n_envs, normalize (a bool
# or a "dict(...)" of VecNormalize keywords), policy_kwargs (a string the zoo evaluates, nn = torch.nn),
# env_wrapper (the policy input, inside each env: agents.policies.wrappers.FeatureObservation, then
# HistoryObservation: the last `length` observations and actions), vec_env_wrapper (reward shaping:
# agents.training.shaping.VecRewardShaping).  Schedules: "lin_<x>" decays linearly from x to 0.
# The vfl_train block (the zoo reads only env ids) holds what only vfl train builds.

vfl_train:
  vfl_env/FollowTheLeader-v1:
    # 16 groups of 4 envs, each group one scenario of agents.benchmark.distribution, re-drawn every 3 rollouts
    scenarios: {envs_per_group: 4, redraw_every: 3}
  vfl_env/formation_v1:
    # 16 scenarios of agents.benchmark.distribution (every link of a copy at its slot), drawn once per run
    scenarios: {envs_per_group: 1}

vfl_env/FollowTheLeader-v1:
  # 2e6 with the learning rate decayed linearly to 0 (lin_3e-4), chosen on the training-side validation set:
  # with the decay more steps do not make the follower worse, as a constant 3e-4 to 2e6 did
  # (docs/learning/README.md; the recipe of docs/learning/runs/seeds/ppo-lin2m-seed*)
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  n_envs: 64
  env_wrapper:
    - agents.policies.wrappers.FeatureObservation: {features: slot_error}  # p - p*, |p| - |p*|, bearing error
    - agents.policies.wrappers.HistoryObservation: {length: 4}
  vec_env_wrapper:
    # reward -= 0.005 |da/dt|^2 (s^2), and -= 25 when an episode ends in collision or loss of sight
    - agents.training.shaping.VecRewardShaping: {action_rate_weight: 0.005, failure_penalty: 25.0}
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 128
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[128, 128], activation_fn=nn.Tanh, log_std_init=-1.0)"

vfl_env/formation_v1:
  # the single follower's recipe (features, shaping, the linear decay) with parameter sharing over the
  # links of chains of 3 (vfl train --env formation); 2e6 steps of followers, 16 copies x 3 = 48 slots
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  n_envs: 16            # copies; each holds n_followers slots
  env_wrapper:
    - agents.policies.wrappers.FeatureObservation: {features: slot_error}
    - agents.policies.wrappers.HistoryObservation: {length: 4}
  vec_env_wrapper:
    - agents.training.shaping.VecRewardShaping: {action_rate_weight: 0.005, failure_penalty: 25.0}
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 128
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[128, 128], activation_fn=nn.Tanh, log_std_init=-1.0)"
