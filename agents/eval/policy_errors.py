"""The errors of policy names and of policies that act wrongly (one-line messages)."""

from __future__ import annotations


class PolicyError(ValueError):
    """A policy that cannot be built, or that returned actions the env cannot take.

    The message names the policy as the user gave it (a plug-in's ``module:attr``).
    """


class UnknownPolicyError(PolicyError):
    """A policy name that is neither a baseline, a shipped agent, ``agent:PATH`` nor a plug-in."""


__all__ = ["PolicyError", "UnknownPolicyError"]
