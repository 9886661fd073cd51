"""Evaluation of policies on scenarios: the batched engine, tables, figures, compare, sweep, report.

This package imports no ML framework: a trained agent is loaded (torch and stable-baselines3
imported) only when a policy name asks for one. :func:`evaluate` is the one function that rolls
out policies; everything else here (``compare``, ``sweep``, the thesis report, training's
periodic evaluation) goes through it.
"""

from __future__ import annotations

from agents.eval.engine import evaluate
from agents.eval.results import EvalResult, Trajectory

__all__ = ["EvalResult", "Trajectory", "evaluate"]
