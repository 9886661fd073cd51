# A 3 kg payload on link 2 that the controllers do not know about (their model keeps 1 kg),
# a torque step of up to ±5 N·m on each joint at a random time and band-limited noise.
name: payload-and-gusts
description: >-
  Thesis move with m2 = 3 kg in the plant (controller model 1 kg); per joint a step of
  U(-5, 5) N·m at t ~ U(2, 8) s plus band-limited noise (std 1 N·m, below 2 Hz); 200 N·m
  limits.
env:
  params: {m2: 3.0}
  disturbance:
    - kind: step
      amplitude: [{uniform_absolute: [-5.0, 5.0]}, {uniform_absolute: [-5.0, 5.0]}]
      time: [{uniform_absolute: [2.0, 8.0]}, {uniform_absolute: [2.0, 8.0]}]
    - {kind: noise, std: 1.0, cutoff: 2.0}
nominal: {m1: 1.0, m2: 1.0}
duration: 10.0
episodes: 100
seed: 3000
