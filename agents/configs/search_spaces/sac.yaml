# Search space of `two-link-arm tune --space agents/configs/search_spaces/sac.yaml`: SAC's
# keywords (the format is documented in ppo.yaml beside this file). `algo: sac` makes the
# shipped agents/configs/sac_two_link_arm.yaml the base config without --config; a base config
# of another algorithm, or a searched keyword SAC does not take, is refused before any trial.
algo: sac
space:
  learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
  batch_size: {choice: [128, 256, 512]}
  gamma: {uniform: [0.97, 0.995]}
  tau: {loguniform: [1.0e-3, 5.0e-2]}
  # gradient steps per step of the 8 arms: 0.25 to 1 update per transition
  gradient_steps: {choice: [2, 4, 8]}
  learning_starts: {choice: [1000, 10000]}
  policy_kwargs.net_arch: {choice: [[64, 64], [128, 128], [256, 256], [400, 300]]}
  shaping.precision_weight: {uniform: [0.0, 1.0]}
# the base config's own values first
initial:
  - {learning_rate: 7.3e-4, batch_size: 256, gamma: 0.98, tau: 0.02, gradient_steps: 4,
     learning_starts: 10000, policy_kwargs.net_arch: [128, 128], shaping.precision_weight: 0.5}
