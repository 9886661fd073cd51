TwoLinkArm-v0:
  n_envs: 32
  n_timesteps: 3000000
  policy: MlpPolicy
  scenario: null
  env_kwargs: {}
  env_mixture:
  - name: setpoints
    n_envs: 12
    env_kwargs:
      dt: 0.01
      substeps: 2
      params:
        m1: 1.0
        m2: 1.0
        l1: 1.0
        l2: 1.0
        g: 9.8
        friction: [0.1, 0.1]
        coulomb: [1.0, 1.0]
        lc1: null
        lc2: null
        I1: 0.0
        I2: 0.0
      max_torque: [200.0, 200.0]
      task:
        kind: setpoint
        q0:
        - uniform_absolute: [-3.141592653589793, 3.141592653589793]
        - uniform_absolute: [-3.141592653589793, 3.141592653589793]
        qd:
        - uniform_absolute: [-3.141592653589793, 3.141592653589793]
        - uniform_absolute: [-3.141592653589793, 3.141592653589793]
        dq0: [0.0, 0.0]
        move_time: 0.0
      randomization:
        m1:
          uniform_scale: [0.5, 2.0]
        m2:
          uniform_scale: [0.5, 2.0]
        l1: null
        l2: null
        friction:
          uniform_absolute: [0.05, 0.2]
        coulomb:
          uniform_absolute: [0.5, 2.0]
        lc1: null
        lc2: null
        I1:
          uniform_absolute: [0.0, 0.1]
        I2:
          uniform_absolute: [0.0, 0.1]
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
      observation_noise: [0.0, 0.0]
      reward_tracking_weight: 1.0
      reward_velocity_weight: 0.01
      reward_control_weight: 0.01
      divergence_penalty: 1000.0
      max_speed: 100.0
      actuator:
        delay: 1
        time_constant:
        - uniform_absolute: [0.01, 0.04]
        - uniform_absolute: [0.01, 0.04]
        rate_limit:
        - uniform_absolute: [2500.0, 10000.0]
        - uniform_absolute: [2500.0, 10000.0]
      sensor: {encoder_counts: 4096, velocity: difference, velocity_filter: 0.01,
        delay: 0}
      joint_limits: null
  - name: min-jerk
    n_envs: 6
    env_kwargs:
      dt: 0.01
      substeps: 2
      params:
        m1: 1.0
        m2: 1.0
        l1: 1.0
        l2: 1.0
        g: 9.8
        friction: [0.1, 0.1]
        coulomb: [1.0, 1.0]
        lc1: null
        lc2: null
        I1: 0.0
        I2: 0.0
      max_torque: [200.0, 200.0]
      task:
        kind: setpoint
        q0:
        - uniform_absolute: [-3.141592653589793, 3.141592653589793]
        - uniform_absolute: [-3.141592653589793, 3.141592653589793]
        qd:
        - uniform_absolute: [-3.141592653589793, 3.141592653589793]
        - uniform_absolute: [-3.141592653589793, 3.141592653589793]
        dq0: [0.0, 0.0]
        move_time: 1.5
      randomization:
        m1:
          uniform_scale: [0.5, 2.0]
        m2:
          uniform_scale: [0.5, 2.0]
        l1: null
        l2: null
        friction:
          uniform_absolute: [0.05, 0.2]
        coulomb:
          uniform_absolute: [0.5, 2.0]
        lc1: null
        lc2: null
        I1:
          uniform_absolute: [0.0, 0.1]
        I2:
          uniform_absolute: [0.0, 0.1]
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
      observation_noise: [0.0, 0.0]
      reward_tracking_weight: 1.0
      reward_velocity_weight: 0.01
      reward_control_weight: 0.01
      divergence_penalty: 1000.0
      max_speed: 100.0
      actuator:
        delay: 1
        time_constant:
        - uniform_absolute: [0.01, 0.04]
        - uniform_absolute: [0.01, 0.04]
        rate_limit:
        - uniform_absolute: [2500.0, 10000.0]
        - uniform_absolute: [2500.0, 10000.0]
      sensor: {encoder_counts: 4096, velocity: difference, velocity_filter: 0.01,
        delay: 0}
      joint_limits: null
  - name: sinusoids
    n_envs: 14
    env_kwargs:
      dt: 0.01
      substeps: 2
      params:
        m1: 1.0
        m2: 1.0
        l1: 1.0
        l2: 1.0
        g: 9.8
        friction: [0.1, 0.1]
        coulomb: [1.0, 1.0]
        lc1: null
        lc2: null
        I1: 0.0
        I2: 0.0
      max_torque: [200.0, 200.0]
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
        start_offset: [0.0, 0.0]
      randomization:
        m1:
          uniform_scale: [0.5, 2.0]
        m2:
          uniform_scale: [0.5, 2.0]
        l1: null
        l2: null
        friction:
          uniform_absolute: [0.05, 0.2]
        coulomb:
          uniform_absolute: [0.5, 2.0]
        lc1: null
        lc2: null
        I1:
          uniform_absolute: [0.0, 0.1]
        I2:
          uniform_absolute: [0.0, 0.1]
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
      observation_noise: [0.0, 0.0]
      reward_tracking_weight: 1.0
      reward_velocity_weight: 0.01
      reward_control_weight: 0.01
      divergence_penalty: 1000.0
      max_speed: 100.0
      actuator:
        delay: 1
        time_constant:
        - uniform_absolute: [0.01, 0.04]
        - uniform_absolute: [0.01, 0.04]
        rate_limit:
        - uniform_absolute: [2500.0, 10000.0]
        - uniform_absolute: [2500.0, 10000.0]
      sensor: {encoder_counts: 4096, velocity: difference, velocity_filter: 0.01,
        delay: 0}
      joint_limits: null
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0,
    epsilon: 1.0e-08}
  features:
    error_scales: [0.1, 0.02]
    velocity_scales: [1.0, 0.1]
  shaping: {precision_weight: 0.5, precision_scale: 0.05, action_scale: 1.0, action_rate_weight: 0.5,
    mean_action_rate_weight: 0.0}
  eval: {freq: 100000, episodes: 20, seed: 1000000, scenario: hardware-random, success_threshold: 0.9}
  checkpoint_freq: 500000
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
    log_std_init: -1.0
  ppo_update: lean
  action: {kind: direct}
  caps: {temporal_weight: 1.0, spatial_weight: 0.5, spatial_sigma: 0.05}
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
