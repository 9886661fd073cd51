# Random set points reached along a 1.5 s minimum-jerk reference (the controllers see its
# velocity and acceleration in the observation), plant masses within ±20 % of the 1 kg model.
# Run it: two-link-arm compare --scenarios agents/configs/scenarios/minimum_jerk_moves.yaml
name: minimum-jerk-moves
description: >-
  Random start and target in [-2, 2] rad per joint, reached along a 1.5 s minimum-jerk
  reference; both plant masses U(0.8, 1.2) x 1 kg per episode, controller model 1 kg;
  200 N·m limits.
env:
  task: {kind: random, low: -2.0, high: 2.0, move_time: 1.5}
  randomization:
    m1: {uniform_scale: [0.8, 1.2]}
    m2: {uniform_scale: [0.8, 1.2]}
duration: 6.0
episodes: 100
seed: 2000
