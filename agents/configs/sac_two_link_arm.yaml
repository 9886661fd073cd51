# SAC (stable-baselines3's own update) for TwoLinkArm-v0 set-point control on random targets:
# `two-link-arm train --algo sac` without --config. The env, features, shaping and evaluation of
# the tuned PPO config (agents/configs/ppo_two_link_arm.yaml); SAC's keywords are SB3's one to
# one (agents/rl/config.py has every key). Not tuned: a starting point, with the keywords of
# sac_two_link_arm_robust.yaml (raw rewards, rl-zoo3's lr/tau/gamma, 128x128 networks).
TwoLinkArm-v0:
  algo: sac
  n_envs: 8
  n_timesteps: 500000
  policy: MlpPolicy
  scenario: random-targets
  env_kwargs:
    divergence_penalty: 1000.0
  # Rewards not normalized. One seed each, 0 % success in all three: VecNormalize's rewards with
  # SB3's lr/tau/gamma stalled at a 2.8 rad tail error after 400 000 steps; raw rewards and raw
  # observations at 2.4-3.3 rad from 150 000 to 300 000; raw rewards, normalized observations
  # and these keywords (64x64 networks) at 1.3-2.4 rad.
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  features: {error_scales: [0.1, 0.02], velocity_scales: [1.0]}
  shaping: {precision_weight: 0.5, precision_scale: 0.05, action_scale: 1.0, action_rate_weight: 0.5}
  eval: {freq: 50000, episodes: 20, seed: 1000000, scenario: random-targets, success_threshold: 0.9}
  checkpoint_freq: 100000
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: relu
  learning_rate: 7.3e-4
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.02
  gamma: 0.98
  train_freq: 1
  gradient_steps: 4
  ent_coef: auto
