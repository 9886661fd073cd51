r"""The ``two-link-arm tune`` subcommand: a PPO, SAC or TD3 hyperparameter search on Ray Tune.

Example::

    two-link-arm tune --space agents/configs/search_spaces/ppo.yaml --trials 20 \\
        --timesteps 3e5 --out runs/tune
    two-link-arm train --config runs/tune/best_config.yml --out runs/ppo_best

Bad input prints one line and exits with status 2; Ctrl-C exits 130 and leaves no output.
"""

from __future__ import annotations

import argparse
import textwrap
from typing import Any

from agents.cli.argtypes import positive_int, seed_int, timesteps
from agents.cli.errors import UsageError
from agents.cli.parser import add_command
from agents.eval.backends import import_ray
from agents.eval.jobs import BackendUnavailableError

DESCRIPTION = textwrap.fill(
    "Search PPO, SAC or TD3 hyperparameters with Ray Tune: Optuna's TPE proposes the trials, "
    "each trains the base config's algorithm for "
    "--timesteps steps and reports its periodic evaluation's success rate, on which ASHA stops "
    "weak trials early. Writes DIR/best_config.yml (the base config with the best trial's "
    "settings; train --config takes it), DIR/trials.csv and trials.md (every trial, failed "
    "ones with their error), DIR/trials/ (Ray Tune's files) and run_card.json. Runs on Ray: a "
    "new local instance unless --address says otherwise. The search space format is documented "
    "in agents/configs/search_spaces/ppo.yaml; sac.yaml beside it searches SAC's keywords (its "
    "algo key makes SAC's default config the base).",
    width=79,
)


def add_parser(subparsers: Any) -> None:
    """Register ``tune``; its handler is :func:`run`."""
    p = add_command(
        subparsers,
        "tune",
        help="search PPO, SAC or TD3 hyperparameters on Ray Tune (writes best_config.yml)",
        description=DESCRIPTION,
        epilog="example:\n  two-link-arm tune --space agents/configs/search_spaces/ppo.yaml "
        "--trials 20 --timesteps 3e5 --out runs/tune",
    )
    p.add_argument(
        "--config",
        default=None,
        metavar="FILE",
        help="base config (default: the shipped default config of the space's algo, PPO's "
        "without one)",
    )
    p.add_argument("--space", required=True, metavar="FILE", help="search space YAML")
    p.add_argument("--trials", type=positive_int, default=20, metavar="N", help="trials")
    p.add_argument(
        "--timesteps",
        type=timesteps,
        default=None,
        metavar="N",
        help="training steps per trial (default: the base config's n_timesteps)",
    )
    p.add_argument(
        "--n-envs", type=positive_int, default=None, metavar="N", help="training arms per trial"
    )
    p.add_argument(
        "--seed",
        type=seed_int,
        default=0,
        metavar="K",
        help="training seed of every trial and seed of the sampler (default: 0)",
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="the Ray cluster: 'auto', HOST:PORT or ray://HOST:PORT (default: RAY_ADDRESS if "
        "set, else a new local Ray instance sized to this machine)",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (new or empty)")
    p.add_argument("--force", action="store_true", help="replace an earlier output in --out")
    p.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run ``tune`` with parsed ``args``; returns the exit status (errors raise)."""
    try:
        import_ray()
    except BackendUnavailableError as exc:
        raise BackendUnavailableError(str(exc).replace("--backend ray", "tune")) from None
    from agents.rl import tune as tune_mod  # Ray, stable-baselines3 and torch

    try:
        out, _ = tune_mod.tune_hyperparameters(
            args.space,
            args.out,
            config=args.config,
            trials=args.trials,
            timesteps=args.timesteps,
            n_envs=args.n_envs,
            seed=args.seed,
            address=args.address,
            force=args.force,
            verbose=0 if args.quiet else 1,
            log=(lambda _m: None) if args.quiet else None,
        )
    except RuntimeError as exc:  # every trial failed (their errors are in the message)
        raise UsageError(str(exc)) from None
    if not args.quiet:
        print(out / tune_mod.BEST_CONFIG)
    return 0
