# Domain-randomized variant of ppo_two_link_arm.yaml (an example, not tuned or shipped): plant
# masses scaled by U(0.5, 2) per episode and a random sinusoidal disturbance on both joints, so
# that the agent meets random-masses and thesis-disturbance-like conditions in training.
# Evaluation stays on random-targets (nominal plant) so its numbers compare with the default.
TwoLinkArm-v0:
  n_envs: 16
  n_timesteps: 2000000
  policy: MlpPolicy
  scenario: random-targets
  env_kwargs:
    divergence_penalty: 1000.0
    randomization:
      m1: {uniform_scale: [0.5, 2.0]}
      m2: {uniform_scale: [0.5, 2.0]}
    disturbance:
      - kind: sinusoid
        amplitude: [{uniform_absolute: [0.0, 3.0]}, {uniform_absolute: [0.0, 3.0]}]
        frequency: [{uniform_absolute: [0.2, 2.0]}, {uniform_absolute: [0.2, 2.0]}]
        phase: [{uniform_absolute: [0.0, 6.283185307179586]}, {uniform_absolute: [0.0, 6.283185307179586]}]
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  features: {error_scales: [0.2, 0.05, 0.01], velocity_scales: [1.0]}
  shaping: {precision_weight: 1.0, precision_scale: 0.03, action_scale: 1.0}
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
