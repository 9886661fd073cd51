# Smoothness ablation, method `combo`: the best combination, CAPS (as `caps`) and the 30 ms
# action filter (as `lowpass`) with the robust config's action-rate penalty.
# Everything else is agents/configs/ppo_two_link_arm_robust.yaml (the task mixture with randomized
# masses and disturbances) with a budget of 2 M steps; tests/test_agents.py checks that.
# Trained by two-link-arm train --config THIS --seed K --out runs/abl/combo/seed_K (K = 0, 1, 2);
# agents/shipped/smoothness_ablation.py evaluates the seeds (docs/ppo.md has the table).
TwoLinkArm-v0:
  n_timesteps: 2000000
  policy: MlpPolicy
  scenario: random-targets
  env_kwargs:
    divergence_penalty: 1000.0
    randomization:
      m1:
        uniform_scale: [0.5, 2.0]
      m2:
        uniform_scale: [0.5, 2.0]
    disturbance:
    - kind: sinusoid
      amplitude:
      - uniform_absolute: [0.0, 2.0]
      - uniform_absolute: [0.0, 2.0]
      frequency:
      - uniform_absolute: [0.2, 2.0]
      - uniform_absolute: [0.2, 2.0]
      phase:
      - uniform_absolute: [0.0, 6.283185307179586]
      - uniform_absolute: [0.0, 6.283185307179586]
    - kind: step
      amplitude:
      - uniform_absolute: [-2.0, 2.0]
      - uniform_absolute: [-2.0, 2.0]
      time:
      - uniform_absolute: [0.0, 8.0]
      - uniform_absolute: [0.0, 8.0]
  env_mixture:
  - {name: setpoints, n_envs: 12}
  - name: min-jerk
    n_envs: 6
    env_kwargs:
      task: {kind: random, low: -3.141592653589793, high: 3.141592653589793, move_time: 1.5}
  - name: sinusoids
    n_envs: 14
    env_kwargs:
      task:
        kind: tracking
        center:
        - uniform_absolute: [-1.5, 1.5]
        - uniform_absolute: [-1.5, 1.5]
        amplitude:
        - uniform_absolute: [0.0, 1.2]
        - uniform_absolute: [0.0, 1.2]
        frequency:
        - uniform_absolute: [0.05, 0.5]
        - uniform_absolute: [0.05, 0.5]
        phase:
        - uniform_absolute: [0.0, 6.283185307179586]
        - uniform_absolute: [0.0, 6.283185307179586]
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  features:
    error_scales: [0.1, 0.02]
    velocity_scales: [1.0, 0.1]
  shaping: {precision_weight: 0.5, precision_scale: 0.05, action_scale: 1.0, action_rate_weight: 0.5}
  eval: {freq: 100000, episodes: 20, seed: 1000000, scenario: random-targets, success_threshold: 0.9}
  checkpoint_freq: 500000
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
    log_std_init: -1.0
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  caps: {temporal_weight: 1.0, spatial_weight: 0.5, spatial_sigma: 0.05}
  action: {kind: lowpass, time_constant: 0.03}
