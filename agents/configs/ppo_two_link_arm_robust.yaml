# ppo-robust: PPO trained on a task mixture, for the whole job (the project's config format for
# `two-link-arm train`, SB3 PPO keywords one to one; agents/rl/config.py documents every key). Every arm sees a randomized plant (both
# masses scaled by U(0.5, 2) per episode) and torque disturbances (per joint a sinusoid of
# U(0, 2) N.m at U(0.2, 2) Hz, random phase, plus a step of U(-2, 2) N.m at U(0, 8) s); the arms
# are split into groups by task: random set points, minimum-jerk moves between random points,
# and sinusoidal references of random amplitude, frequency and phase. The policy observes only
# the controller's observation (q, dq, reference and its derivatives, error); the controller
# model, the masses and the disturbance are never shown to it. 200 N.m limits, as the env.
TwoLinkArm-v0:
  n_timesteps: 3000000
  policy: MlpPolicy
  scenario: random-targets
  env_kwargs:
    divergence_penalty: 1000.0
    randomization:
      m1: {uniform_scale: [0.5, 2.0]}
      m2: {uniform_scale: [0.5, 2.0]}
    disturbance:
      - kind: sinusoid
        amplitude: [{uniform_absolute: [0.0, 2.0]}, {uniform_absolute: [0.0, 2.0]}]
        frequency: [{uniform_absolute: [0.2, 2.0]}, {uniform_absolute: [0.2, 2.0]}]
        phase: [{uniform_absolute: [0.0, 6.283185307179586]}, {uniform_absolute: [0.0, 6.283185307179586]}]
      - kind: step
        amplitude: [{uniform_absolute: [-2.0, 2.0]}, {uniform_absolute: [-2.0, 2.0]}]
        time: [{uniform_absolute: [0.0, 8.0]}, {uniform_absolute: [0.0, 8.0]}]
  # 32 arms in all; arm i gets seed (run seed + i), group by group in this order.
  env_mixture:
    - name: setpoints          # start and target uniform in [-pi, pi] per joint, reference a step
      n_envs: 12
    - name: min-jerk           # the same points joined by a 1.5 s minimum-jerk reference
      n_envs: 6
      env_kwargs:
        task: {kind: random, low: -3.141592653589793, high: 3.141592653589793, move_time: 1.5}
    - name: sinusoids          # qd = c + A sin(2 pi f t + phi), starting on the reference
      n_envs: 14
      env_kwargs:
        task:
          kind: tracking
          center: [{uniform_absolute: [-1.5, 1.5]}, {uniform_absolute: [-1.5, 1.5]}]
          amplitude: [{uniform_absolute: [0.0, 1.2]}, {uniform_absolute: [0.0, 1.2]}]
          frequency: [{uniform_absolute: [0.05, 0.5]}, {uniform_absolute: [0.05, 0.5]}]
          phase: [{uniform_absolute: [0.0, 6.283185307179586]}, {uniform_absolute: [0.0, 6.283185307179586]}]
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  # tanh(e / s) and tanh((dq - dqd) / s): fine error scales for the 0.02 rad criterion and a
  # fine velocity-error scale for following a moving reference.
  features: {error_scales: [0.1, 0.02], velocity_scales: [1.0, 0.1]}
  shaping: {precision_weight: 0.5, precision_scale: 0.05, action_scale: 1.0, action_rate_weight: 0.5}
  # Time to competence is measured on random-targets (nominal plant, no disturbance).
  eval: {freq: 100000, episodes: 20, seed: 1000000, scenario: random-targets, success_threshold: 0.9}
  checkpoint_freq: 500000
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
    log_std_init: -1.0
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
