# TD3 (stable-baselines3's own update) for TwoLinkArm-v0 set-point control on random targets:
# `two-link-arm train --algo td3` without --config. The env, features, shaping and evaluation of
# the tuned PPO config (agents/configs/ppo_two_link_arm.yaml); TD3's keywords are SB3's one to
# one (agents/rl/config.py has every key). Not tuned: a starting point.
TwoLinkArm-v0:
  algo: td3
  n_envs: 8
  n_timesteps: 500000
  policy: MlpPolicy
  scenario: random-targets
  env_kwargs:
    divergence_penalty: 1000.0
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  features: {error_scales: [0.1, 0.02], velocity_scales: [1.0]}
  shaping: {precision_weight: 0.5, precision_scale: 0.05, action_scale: 1.0, action_rate_weight: 0.5}
  eval: {freq: 50000, episodes: 20, seed: 1000000, scenario: random-targets, success_threshold: 0.9}
  checkpoint_freq: 100000
  policy_kwargs:
    net_arch: [256, 256]
    activation_fn: relu
  learning_rate: 1.0e-3
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 4
  # Gaussian exploration of 0.1 of the torque range per joint; target smoothing as SB3's.
  action_noise: {kind: normal, sigma: 0.1}
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
