# Search space of `two-link-arm tune --space agents/configs/search_spaces/ppo.yaml`.
#
# space: one entry per searched setting of the experiment config (agents/rl/config.py).
#   The key is a config key (a PPO keyword such as learning_rate, or n_envs) or a dotted path
#   into one of its mappings (policy_kwargs.net_arch, shaping.precision_weight, eval.freq).
#   The value names one distribution:
#     {uniform: [LOW, HIGH]}      a float drawn uniformly from [LOW, HIGH]
#     {loguniform: [LOW, HIGH]}   a float whose logarithm is uniform (LOW > 0)
#     {int: [LOW, HIGH]}          an integer from LOW to HIGH, both included
#     {choice: [A, B, ...]}       one of the values (any YAML value: numbers, lists, mappings)
#   Every sampled config is validated like a config file: an invalid combination fails its
#   trial (reported in trials.csv), not the search.
# initial: optional list of points tried first (each maps some or all keys of `space` to a
#   value; for a `choice` the value itself), e.g. the shipped config as a reference.
#
# Keys not in `space` keep the base config's values (--config, default: the shipped
# agents/configs/ppo_two_link_arm.yaml); each trial trains for --timesteps steps and reports the
# periodic evaluation's success rate (eval.freq), on which ASHA stops weak trials early.
space:
  learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
  n_steps: {choice: [128, 256, 512]}
  batch_size: {choice: [128, 256]}
  n_epochs: {int: [5, 15]}
  gamma: {uniform: [0.97, 0.995]}
  gae_lambda: {uniform: [0.9, 0.98]}
  ent_coef: {loguniform: [1.0e-6, 1.0e-2]}
  policy_kwargs.net_arch: {choice: [[64, 64], [128, 128], [256, 256]]}
  shaping.precision_weight: {uniform: [0.0, 1.0]}
initial:
  - {learning_rate: 3.0e-4, n_steps: 256, batch_size: 256, n_epochs: 10, gamma: 0.99,
     gae_lambda: 0.95, ent_coef: 1.0e-6, policy_kwargs.net_arch: [64, 64],
     shaping.precision_weight: 0.5}
