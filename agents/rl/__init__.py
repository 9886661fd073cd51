"""Reinforcement learning with stable-baselines3 and torch.

Configs, the batched VecEnv adapter, training, saved agents. Importing this package is cheap:
SB3 and torch are imported by the functions that need them.
"""
