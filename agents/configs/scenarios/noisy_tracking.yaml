# Tracking a faster sinusoid (0.5 Hz on both joints, random phase) with measurement noise on
# the angles (2 mrad) and velocities (0.02 rad/s) that every policy sees.
name: noisy-tracking
description: >-
  Track qd = 0.5 sin(2π 0.5 t + φ) rad per joint, φ ~ U(0, 2π), starting on the reference;
  observation noise 0.002 rad and 0.02 rad/s; 1 kg arm, 200 N·m limits.
env:
  task:
    kind: tracking
    amplitude: [0.5, 0.5]
    frequency: [0.5, 0.5]
    phase: [{uniform_absolute: [0.0, 6.283185307179586]}, {uniform_absolute: [0.0, 6.283185307179586]}]
  observation_noise: [0.002, 0.02]
duration: 10.0
episodes: 100
seed: 4000
