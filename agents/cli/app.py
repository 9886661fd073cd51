"""The ``two-link-arm`` command line: list, evaluate, compare, sweep, reproduce, train, tune...

Every subcommand is one module of :mod:`agents.cli` (its arguments, shared ones through argparse
parents from :mod:`agents.cli.options`, and a thin ``run`` over the library: :mod:`agents.eval`,
:mod:`agents.thesis`, :mod:`agents.rl`). Results go under ``--out``: the folder is built beside it
and renamed into place at the end, so an interrupted run leaves no half-written output. User
errors (unknown names, bad numbers, bad files, an occupied ``--out``) print one line and exit with
status 2, without a traceback (:mod:`agents.cli.errors`).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from typing import Final

from agents.cli import (
    breakeven,
    compare,
    evaluate,
    export,
    listing,
    reproduce,
    schema,
    sweep,
    train,
    tune,
)
from agents.cli.errors import EXIT_INTERRUPTED, EXIT_TERMINATED, guarded
from agents.cli.parser import PROG, Formatter, Parser
from agents.eval import policies as policy_names
from agents.policy.shipped import SHIPPED_AGENTS
from agents.policy.threads import THREADS_VARIABLE
from agents.processes import Terminated, sigterm_as_interrupt
from two_link_env import __version__

COMMANDS: Final = (
    listing,
    evaluate,
    compare,
    sweep,
    breakeven,
    reproduce,
    train,
    tune,
    schema,
    export,
)
"""The subcommands' modules, in the order of the help."""

EPILOG = f"""\
examples:
  {PROG} list                                   # policies and scenarios
  {PROG} evaluate --policy smc-bl --scenario thesis-nominal --out runs/smc
  {PROG} evaluate --policy agent:runs/ppo/best --scenario random-targets --out runs/ppo-eval
  {PROG} compare --out runs/compare --force     # every policy but mpc-ipopt, every scenario
  {PROG} compare --policies pid smc --scenarios thesis-heavy my_scenario.yaml --out runs/cmp
  {PROG} compare --policies my_pd.py:MyPD pid --scenarios random-targets --out runs/my-pd
  {PROG} sweep --policies pid smc-bl --mass-scales 1 2 5 --amplitudes 0 5 --out runs/sweep
  {PROG} break-even --out runs/breakeven           # where ppo-robust overtakes the models
  {PROG} reproduce --out report/                # the thesis report (under a minute)

Policies are baseline names ({", ".join(policy_names.baseline_names()) or "none installed"}),
{", ".join(f"`{n}`" for n in SHIPPED_AGENTS)} (the shipped agents), `agent:PATH` (a trained
agent's folder, PPO, SAC or TD3; `ppo:PATH` is the same) or a plug-in: `module.path:attr` or
`path/to/file.py:attr` (a class with predict/reset, or a factory(env, nominal)), or a name an
installed package adds.
Scenarios are built-in names or YAML files.
Every policy in a run meets the same seeds: episode i of a scenario is reset with seed + i.
Exit status: 0 on success, 2 on a usage error, 1 if a worker process died, 130 when
interrupted (Ctrl-C), 143 when terminated (SIGTERM).
"""


def build_parser() -> Parser:
    """The ``two-link-arm`` argument parser with every subcommand."""
    parser = Parser(
        prog=PROG,
        description="Evaluate, compare and reproduce controllers of a planar two-link arm "
        "(PID, sliding mode, computed torque, PPO, SAC, TD3) on named scenarios.",
        epilog=EPILOG,
        formatter_class=Formatter,
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``two-link-arm`` console script; returns the exit status.

    Exit status 0 on success; 2 for every error in the user's input, printed as one line; 1
    when a worker process died; 130 when interrupted by Ctrl-C and 143 by SIGTERM, with no
    output left behind and no worker process left running.
    """
    # torch (a loaded agent, training) runs one thread unless told otherwise: on a shared
    # machine two threads collapse when another process holds a core
    os.environ.setdefault(THREADS_VARIABLE, "1")
    with sigterm_as_interrupt() as sigterm:
        try:
            args = build_parser().parse_args(argv)
        except KeyboardInterrupt as exc:
            stopped = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
            print(f"{PROG}: {stopped}; no output was written", file=sys.stderr)
            return EXIT_TERMINATED if sigterm.terminated else EXIT_INTERRUPTED
        code = guarded(f"{PROG} {args.command}", lambda: args.handler(args))
    # a subcommand that handles its own interrupt (train saves a checkpoint) returns 130
    return EXIT_TERMINATED if sigterm.terminated and code == EXIT_INTERRUPTED else code


if __name__ == "__main__":
    sys.exit(main())
