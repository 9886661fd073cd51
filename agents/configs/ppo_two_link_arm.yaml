# Tuned PPO for TwoLinkArm-v0 set-point control on random targets: the project's experiment config
# (keyed by env id, stable-baselines3 PPO keywords one to one; agents/rl/config.py has every key),
# read by `two-link-arm train`. The same training in rl-baselines3-zoo's format, for
# `python -m rl_zoo3.train`, is agents/configs/zoo/ppo.yml.
TwoLinkArm-v0:
  n_envs: 16
  n_timesteps: 1500000
  policy: MlpPolicy
  # Train on the evaluation scenario itself: start and target uniform in [-pi, pi] per joint,
  # 1 kg arm, 200 N.m limits.
  scenario: random-targets
  env_kwargs:
    # Spinning the arm off to |dq| > 100 rad/s must never pay better than holding it.
    divergence_penalty: 1000.0
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  # tanh(e / s): normalized errors of 0.02 rad are invisible next to errors of radians.
  features: {error_scales: [0.1, 0.02], velocity_scales: [1.0]}
  # Training-only shaping: bonus 0.5 * exp(-|e| / 0.05) per step pays for precision near the
  # target; the penalty 0.5 * |a_t - a_{t-1}|^2 cuts torque chattering ~40x at no cost in success.
  shaping: {precision_weight: 0.5, precision_scale: 0.05, action_scale: 1.0, action_rate_weight: 0.5}
  eval: {freq: 50000, episodes: 20, seed: 1000000, scenario: random-targets, success_threshold: 0.9}
  checkpoint_freq: 100000
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
    log_std_init: -1.0
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
