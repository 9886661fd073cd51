# rl-zoo3 hyperparameters (its own format, read by `python -m rl_zoo3.train --conf-file`) for SAC
# on TwoLinkArm-v0. It trains what `two-link-arm train --algo sac` trains with the project's
# default SAC config agents/configs/sac_two_link_arm.yaml: the same env, observation features,
# reward shaping, normalization and SAC keywords (tests/test_zoo.py checks that the two agree).
#
#   python -m rl_zoo3.train --algo sac --env TwoLinkArm-v0 --gym-packages two_link_env \
#       --conf-file agents/configs/zoo/sac.yml --seed 0
#
# `two-link-arm train --config agents/configs/zoo/sac.yml` reads it as SAC (the file's name is
# the algorithm, as the zoo's hyperparams/sac.yml). The project config's `eval` and
# `checkpoint_freq` have no key here: the zoo evaluates and saves from its command line.
TwoLinkArm-v0:
  n_envs: 8
  n_timesteps: 500000
  policy: MlpPolicy
  env_kwargs: {task: random, divergence_penalty: 1000.0}
  env_wrapper:
    - agents.rl.zoo.TrainingEnvWrapper:
        features: {error_scales: [0.1, 0.02], velocity_scales: [1.0]}
        shaping: {precision_weight: 0.5, precision_scale: 0.05, action_scale: 1.0,
                  action_rate_weight: 0.5}
  # VecNormalize keywords; the zoo adds gamma from below.
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  policy_kwargs: "dict(net_arch=[128, 128], activation_fn=nn.ReLU)"
  learning_rate: 7.3e-4
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.02
  gamma: 0.98
  train_freq: 1
  gradient_steps: 4
  ent_coef: auto
