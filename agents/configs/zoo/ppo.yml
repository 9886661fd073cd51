# rl-zoo3 hyperparameters (its own format, read by `python -m rl_zoo3.train --conf-file`) for PPO
# on TwoLinkArm-v0. It trains what `two-link-arm train` trains with the project's default config
# agents/configs/ppo_two_link_arm.yaml: the same env, observation features, reward shaping,
# normalization and PPO keywords (tests/test_zoo.py checks that the two files agree).
#
#   python -m rl_zoo3.train --algo ppo --env TwoLinkArm-v0 --gym-packages two_link_env \
#       --conf-file agents/configs/zoo/ppo.yml --seed 0
#   python -m rl_zoo3.enjoy --algo ppo --env TwoLinkArm-v0 --gym-packages two_link_env \
#       -f logs --no-render --deterministic -n 1000
#
# The project config's `eval` and `checkpoint_freq` have no key here: the zoo evaluates and saves
# checkpoints from its command line (--eval-freq, --eval-episodes, --save-freq).
TwoLinkArm-v0:
  n_envs: 16
  n_timesteps: 1500000
  policy: MlpPolicy
  # The project config's `scenario: random-targets` (start and target uniform in [-pi, pi] per
  # joint; 1 kg arm, 200 N.m limits) plus its env_kwargs, as gym.make keywords.
  env_kwargs: {task: random, divergence_penalty: 1000.0}
  # The project config's `features` and `shaping`, applied by the project's wrapper (the same
  # functions as the VecEnv of `two-link-arm train`).
  env_wrapper:
    - agents.rl.zoo.TrainingEnvWrapper:
        features: {error_scales: [0.1, 0.02], velocity_scales: [1.0]}
        shaping: {precision_weight: 0.5, precision_scale: 0.05, action_scale: 1.0,
                  action_rate_weight: 0.5}
  # VecNormalize keywords; the zoo adds gamma from below.
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0)"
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
