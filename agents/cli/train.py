"""The ``two-link-arm train`` subcommand (also runnable as ``python -m agents.cli.train``).

Examples::

    two-link-arm train --algo ppo --out runs/ppo                      # tuned default config
    two-link-arm train --algo ppo --config my.yaml --seed 3 --timesteps 2e6 --out runs/ppo3
    two-link-arm train --algo sac --out runs/sac                      # SAC's default config
    two-link-arm train --config agents/configs/sac_two_link_arm_robust.yaml --out runs/sac-r
    two-link-arm train --resume runs/ppo                              # continue after Ctrl-C
    two-link-arm train --seeds 0-4 --backend ray --out runs/ppo5      # 5 seeds in parallel
    two-link-arm train --summarize runs/ppo5                          # across-seed summary

Bad input prints one line and exits with status 2; Ctrl-C saves a checkpoint and exits 130.
Training itself (stable-baselines3 and torch) is imported only when a run starts.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

from agents.cli import options
from agents.cli.argtypes import positive_int, timesteps, training_seed
from agents.cli.errors import EXIT_INTERRUPTED, EXIT_TERMINATED, UsageError, guarded
from agents.cli.parser import Formatter, Parser, add_command
from agents.eval.backends import import_ray
from agents.eval.seeds import SUMMARY_MD, summarize_runs
from agents.io import output_lock
from agents.processes import sigterm_as_interrupt, sigterm_received
from agents.rl.algos import ALGO_NAMES
from agents.rl.config import VEC_ENVS

PROG: Final = "two-link-arm train"

DESCRIPTION = textwrap.fill(
    "Train PPO, SAC or TD3 (stable-baselines3) on TwoLinkArm-v0 from an experiment config in "
    "the project's YAML format (its key algo names the algorithm; default: the tuned "
    "agents/configs/ppo_two_link_arm.yaml, or agents/configs/ALGO_two_link_arm.yaml with "
    "--algo ALGO) or an rl-zoo3 hyperparameter file such as agents/configs/zoo/ppo.yml. Writes "
    "into --out: run_card.json, config.yml, the final agent (model.zip, vecnormalize.pkl, "
    "policy.npz, agent.json), best/ (best evaluation), checkpoints/ and tb/ (TensorBoard). Load "
    "the result with agents.load(DIR) or use it as policy agent:DIR. PPO's update is the "
    "project's lean implementation of SB3's (the same loss, its gradient written out, Adam "
    "fused; about 1.7x the env steps/s); the config key ppo_update: sb3 runs SB3's own. SAC and "
    "TD3 train with SB3's own update.",
    width=79,
)


def _arguments() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument(
        "--algo",
        default=None,
        choices=list(ALGO_NAMES),
        help="algorithm (default: the config's algo key; ppo without --config); with --config "
        "it must be the config's",
    )
    p.add_argument(
        "--config",
        default=None,
        metavar="FILE",
        help="experiment config (YAML: the project's format or rl-zoo3's) (default: "
        "agents/configs/ALGO_two_link_arm.yaml, ppo's without --algo)",
    )
    p.add_argument(
        "--timesteps",
        type=timesteps,
        default=None,
        metavar="N",
        help="total env steps (default: the config's n_timesteps; 1500000 in the default config)",
    )
    p.add_argument(
        "--seed",
        type=training_seed,
        default=None,
        metavar="K",
        help="seed (default: drawn from the OS, printed and saved in the run card)",
    )
    p.add_argument(
        "--n-envs",
        type=positive_int,
        default=None,
        metavar="N",
        help="parallel training arms (default: the config's n_envs; 16 in the default config)",
    )
    p.add_argument(
        "--scenario",
        default=None,
        metavar="S",
        help="training scenario, a name or a YAML file (default: the config's scenario; "
        "random-targets in the default config)",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="run folder, new or empty (required unless --resume or --summarize)",
    )
    p.add_argument("--resume", default=None, metavar="DIR", help="continue the run folder DIR")
    p.add_argument("--force", action="store_true", help="replace an earlier run in --out")
    p.add_argument(
        "--vec-env",
        default="auto",
        choices=list(VEC_ENVS),
        help="training VecEnv: native batched adapter, SB3 DummyVecEnv, or auto",
    )
    p.add_argument(
        "--seeds",
        nargs="+",
        default=None,
        metavar="K",
        help="train one run per seed into OUT/seed_K/ and summarize them in OUT/seeds.json and "
        "OUT/seeds.md; seeds as 0 1 2 or ranges 0-4 (default: one run, seed --seed)",
    )
    p.add_argument(
        "--summarize",
        default=None,
        metavar="DIR",
        help="only write the across-seed summary of the seed_K/ runs in DIR",
    )
    return p


def _quiet() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    return p


PARENTS: Final = (_arguments, lambda: options.backend(shards=False, workers=False), _quiet)
"""The argument groups of ``train``, in the order of its help."""


def add_parser(subparsers: Any) -> None:
    """Register ``train``; its handler is :func:`run`."""
    p = add_command(
        subparsers,
        "train",
        help="train PPO, SAC or TD3 (writes a run folder with the agent)",
        description=DESCRIPTION,
        epilog="example:\n  two-link-arm train --algo ppo --seed 0 --out runs/ppo",
        parents=[make() for make in PARENTS],
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run ``train`` with parsed ``args``; returns the exit status (0 or 130; errors raise)."""
    quiet = bool(getattr(args, "quiet", False))

    def log(msg: str) -> None:
        if not quiet:
            print(msg, file=sys.stderr, flush=True)

    progress = not getattr(args, "no_progress", False) and sys.stderr.isatty() and not quiet
    if args.summarize is not None:
        summarize_runs(args.summarize)
        if not quiet:
            print(Path(args.summarize) / SUMMARY_MD)
        return 0
    if args.address is not None and args.backend != "ray":
        raise UsageError("--address needs --backend ray")
    if args.seeds is not None and args.seed is not None:
        raise UsageError("give either --seed K or --seeds K1 K2 ...")
    if args.resume is not None:
        extra = [
            name
            for name in ("algo", "config", "seed", "seeds", "n_envs", "scenario", "out")
            if getattr(args, name) is not None
        ]
        if extra:
            flags = ", ".join("--" + n.replace("_", "-") for n in extra)
            raise UsageError(f"--resume continues a run with its own settings; drop {flags}")
    elif args.out is None:
        raise UsageError("--out DIR is required (or --resume DIR)")
    if args.backend == "ray":
        import_ray()  # before anything is written
    # one run at a time writes into a run folder (a lock left by a killed run is taken over)
    with output_lock(args.resume if args.resume is not None else args.out):
        return _run(args, log, progress)


def _run(args: argparse.Namespace, log: Any, progress: bool) -> int:
    """Train or resume, one seed or several, holding the run folder's lock."""
    from agents.rl import multiseed, training  # stable-baselines3 and torch

    quiet = bool(getattr(args, "quiet", False))
    if (
        args.seeds is not None
        or args.backend == "ray"
        or (args.resume is not None and multiseed.is_multiseed(args.resume))
    ):
        return _run_seeds(args, log)
    try:
        if args.resume is not None:
            run_dir = training.resume(
                args.resume,
                timesteps=args.timesteps,
                backend=args.vec_env,
                progress_bar=progress,
                log=log,
            )
        else:
            run_dir = training.train(
                args.config,
                args.out,
                timesteps=args.timesteps,
                seed=args.seed,
                n_envs=args.n_envs,
                scenario=args.scenario,
                force=args.force,
                backend=args.vec_env,
                progress_bar=progress,
                log=log,
                algo=args.algo,
            )
    except training.TrainingInterrupted as exc:
        print(
            f"{PROG}: {_stopped()}; checkpoint saved in {exc.checkpoint}; continue with "
            f"`{PROG} --resume {exc.run_dir}`",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print(f"{PROG}: {_stopped()} before training started; nothing to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not quiet:
        print(Path(run_dir))
    return 0


def _run_seeds(args: argparse.Namespace, log: Any) -> int:
    """``--seeds`` (or ``--backend ray``, or ``--resume`` of a multi-seed folder)."""
    from agents.rl import multiseed, training  # stable-baselines3 and torch

    try:
        if args.resume is not None:
            if not multiseed.is_multiseed(args.resume):
                raise UsageError(
                    "--backend ray resumes multi-seed folders (train --seeds); resume a single "
                    "run with --backend local"
                )
            out = multiseed.resume_seeds(
                args.resume,
                timesteps=args.timesteps,
                vec_env=args.vec_env,
                backend=args.backend,
                address=args.address,
                log=log,
            )
        else:
            seeds = multiseed.parse_seeds(args.seeds) if args.seeds is not None else None
            if seeds is None:  # --backend ray with one seed: a multi-seed folder of one
                seeds = [args.seed if args.seed is not None else training.draw_seed()]
            out = multiseed.train_seeds(
                args.config,
                args.out,
                seeds,
                timesteps=args.timesteps,
                n_envs=args.n_envs,
                scenario=args.scenario,
                force=args.force,
                vec_env=args.vec_env,
                backend=args.backend,
                address=args.address,
                log=log,
                algo=args.algo,
            )
    except KeyboardInterrupt:
        where = args.resume or args.out
        print(
            f"{PROG}: {_stopped()}; the seeds saved checkpoints; continue with "
            f"`{PROG} --resume {where}`",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if not args.quiet:
        print(Path(out))
    return 0


def _stopped() -> str:
    """What stopped the run, for its last line: Ctrl-C or SIGTERM."""
    return "terminated (SIGTERM)" if sigterm_received() else "interrupted"


def main(argv: Sequence[str] | None = None) -> int:
    """Standalone entry point (``python -m agents.cli.train``): ``two-link-arm train``."""
    parser = Parser(
        prog=PROG,
        description=DESCRIPTION,
        formatter_class=Formatter,
        parents=[make() for make in PARENTS],
    )
    args = parser.parse_args(argv)
    with sigterm_as_interrupt() as sigterm:
        code = guarded(PROG, lambda: run(args))
    return EXIT_TERMINATED if sigterm.terminated and code == EXIT_INTERRUPTED else code


if __name__ == "__main__":
    sys.exit(main())
