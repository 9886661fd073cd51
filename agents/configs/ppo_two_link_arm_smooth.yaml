# ppo-smooth: PPO for a real arm, with smooth torques (the project's config format for
# `two-link-arm train`; agents/rl/config.py documents every key). The task mixture of
# ppo_two_link_arm_robust.yaml (set points, minimum-jerk moves, sinusoidal references; masses
# U(0.5, 2) x nominal; a sinusoidal and a step torque disturbance) on the plant of the
# `hardware-random` scenario: viscous U(0.05, 0.2) N.m.s/rad and Coulomb U(0.5, 2) N.m friction
# (with stiction), link inertias U(0, 0.1) kg.m^2, one control period of transport delay, a motor
# lag U(10, 40) ms and a torque-rate limit U(2500, 10000) N.m/s per joint, 4096-count encoders
# and velocity by the encoder's filtered difference. The policy observes the sensor only, never
# the plant. Smoothness: the CAPS terms on the policy mean and the robust config's action-rate
# penalty. (A 30 ms low-pass action on top, the best combination on the ideal plant, lost
# success on this plant, whose actuator already lags: docs/ppo.md, "Smooth torques".)
TwoLinkArm-v0:
  n_timesteps: 3000000
  policy: MlpPolicy
  scenario: random-targets
  env_kwargs:
    divergence_penalty: 1000.0
    params: {friction: [0.1, 0.1], coulomb: [1.0, 1.0]}
    randomization:
      m1: {uniform_scale: [0.5, 2.0]}
      m2: {uniform_scale: [0.5, 2.0]}
      friction: {uniform_absolute: [0.05, 0.2]}
      coulomb: {uniform_absolute: [0.5, 2.0]}
      I1: {uniform_absolute: [0.0, 0.1]}
      I2: {uniform_absolute: [0.0, 0.1]}
    actuator:
      delay: 1
      time_constant: [{uniform_absolute: [0.01, 0.04]}, {uniform_absolute: [0.01, 0.04]}]
      rate_limit: [{uniform_absolute: [2500.0, 10000.0]}, {uniform_absolute: [2500.0, 10000.0]}]
    sensor: {encoder_counts: 4096, velocity: difference, velocity_filter: 0.01}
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
  features: {error_scales: [0.1, 0.02], velocity_scales: [1.0, 0.1]}
  shaping: {precision_weight: 0.5, precision_scale: 0.05, action_scale: 1.0, action_rate_weight: 0.5}
  # lambda_T |mu(s_t) - mu(s_t+1)| + lambda_S |mu(s) - mu(s~)|, s~ ~ N(s, 0.05^2) in normalized inputs
  caps: {temporal_weight: 1.0, spatial_weight: 0.5, spatial_sigma: 0.05}
  # Competence is measured where the agent is meant to work: hardware-random.
  eval: {freq: 100000, episodes: 20, seed: 1000000, scenario: hardware-random, success_threshold: 0.9}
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
