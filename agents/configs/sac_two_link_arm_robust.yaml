# sac-robust: SAC (stable-baselines3's, its own update) on ppo-robust's task mixture: the same
# plant randomization (both masses scaled by U(0.5, 2) per episode), torque disturbances
# (sinusoid + step per joint), task groups (random set points, minimum-jerk moves, sinusoidal
# references, in ppo-robust's proportions), observation features, shaping and evaluation as
# agents/configs/ppo_two_link_arm_robust.yaml; 200 N.m limits, dt 0.01 s, 1000-step episodes.
# The policy observes only the controller's observation, never the masses or the disturbance.
TwoLinkArm-v0:
  algo: sac
  n_timesteps: 1000000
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
  # 16 arms in all, in the proportions of ppo-robust's 12/6/14; arm i gets seed (run seed + i),
  # group by group in this order.
  env_mixture:
    - name: setpoints          # start and target uniform in [-pi, pi] per joint, reference a step
      n_envs: 6
    - name: min-jerk           # the same points joined by a 1.5 s minimum-jerk reference
      n_envs: 3
      env_kwargs:
        task: {kind: random, low: -3.141592653589793, high: 3.141592653589793, move_time: 1.5}
    - name: sinusoids          # qd = c + A sin(2 pi f t + phi), starting on the reference
      n_envs: 7
      env_kwargs:
        task:
          kind: tracking
          center: [{uniform_absolute: [-1.5, 1.5]}, {uniform_absolute: [-1.5, 1.5]}]
          amplitude: [{uniform_absolute: [0.0, 1.2]}, {uniform_absolute: [0.0, 1.2]}]
          frequency: [{uniform_absolute: [0.05, 0.5]}, {uniform_absolute: [0.05, 0.5]}]
          phase: [{uniform_absolute: [0.0, 6.283185307179586]}, {uniform_absolute: [0.0, 6.283185307179586]}]
  # Observations normalized, rewards not: VecNormalize's return statistics never forget the
  # spinning arms of the random warm-up (errors of tens of rad): normalized rewards were about
  # 0.007 per step and the entropy coefficient fell to 0.001 with a flat critic (0/50 in the
  # earlier configs). Raw rewards keep SAC's scale fixed.
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  features: {error_scales: [0.1, 0.02], velocity_scales: [1.0, 0.1]}
  shaping: {precision_weight: 0.5, precision_scale: 0.05, action_scale: 1.0, action_rate_weight: 0.5}
  # Time to competence is measured on random-targets (nominal plant, no disturbance).
  eval: {freq: 100000, episodes: 20, seed: 1000000, scenario: random-targets, success_threshold: 0.9}
  checkpoint_freq: 100000
  policy_kwargs:
    net_arch: [128, 128]      # costs what 64x64 does per gradient step on one CPU thread
    activation_fn: relu
  # rl-zoo3's SAC settings for PyBullet locomotion: lr 7.3e-4, tau 0.02, gamma 0.98.
  learning_rate: 7.3e-4
  # One gradient step per two transitions (16 arms step, 8 updates), from the start of a
  # 10000-transition warm-up of uniform random actions.
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.02
  # gamma 0.98: a horizon of ~50 steps (0.5 s); 0.99 learned slower on set points alone.
  gamma: 0.98
  train_freq: 1
  gradient_steps: 8
  ent_coef: auto
