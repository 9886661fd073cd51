TwoLinkArm-v0:
  algo: sac
  n_envs: 16
  n_timesteps: 1000000
  policy: MlpPolicy
  scenario: null
  env_kwargs: {}
  env_mixture:
  - name: setpoints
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
        friction: [0.0, 0.0]
        coulomb: [0.0, 0.0]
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
        friction: null
        coulomb: null
        lc1: null
        lc2: null
        I1: null
        I2: null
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
        delay: 0
        time_constant: [0.0, 0.0]
        rate_limit: null
      sensor: {encoder_counts: null, velocity: measured, velocity_filter: 0.0, delay: 0}
      joint_limits: null
  - name: min-jerk
    n_envs: 3
    env_kwargs:
      dt: 0.01
      substeps: 2
      params:
        m1: 1.0
        m2: 1.0
        l1: 1.0
        l2: 1.0
        g: 9.8
        friction: [0.0, 0.0]
        coulomb: [0.0, 0.0]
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
        friction: null
        coulomb: null
        lc1: null
        lc2: null
        I1: null
        I2: null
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
        delay: 0
        time_constant: [0.0, 0.0]
        rate_limit: null
      sensor: {encoder_counts: null, velocity: measured, velocity_filter: 0.0, delay: 0}
      joint_limits: null
  - name: sinusoids
    n_envs: 7
    env_kwargs:
      dt: 0.01
      substeps: 2
      params:
        m1: 1.0
        m2: 1.0
        l1: 1.0
        l2: 1.0
        g: 9.8
        friction: [0.0, 0.0]
        coulomb: [0.0, 0.0]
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
        friction: null
        coulomb: null
        lc1: null
        lc2: null
        I1: null
        I2: null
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
        delay: 0
        time_constant: [0.0, 0.0]
        rate_limit: null
      sensor: {encoder_counts: null, velocity: measured, velocity_filter: 0.0, delay: 0}
      joint_limits: null
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0, clip_reward: 10.0,
    epsilon: 1.0e-08}
  features:
    error_scales: [0.1, 0.02]
    velocity_scales: [1.0, 0.1]
  shaping: {precision_weight: 0.5, precision_scale: 0.05, action_scale: 1.0, action_rate_weight: 0.5,
    mean_action_rate_weight: 0.0}
  eval: {freq: 100000, episodes: 20, seed: 1000000, scenario: random-targets, success_threshold: 0.9}
  checkpoint_freq: 100000
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: relu
  action: {kind: direct}
  learning_rate: 0.00073
  buffer_size: 1000000
  learning_starts: 10000
  tau: 0.02
  train_freq: 1
  gradient_steps: 8
  batch_size: 256
  gamma: 0.98
  ent_coef: auto
