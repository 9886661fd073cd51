"""Benchmarks of TwoLinkArm-v0 (speed and memory), run with ``python -m benchmarks.run``."""
