"""The lean PPO update's written-out gradient against ``torch.func`` and ``torch.compile``.

One minibatch gradient of PPO's loss (the default config's network: 22 inputs, two hidden layers
of 64 with tanh, 2 actions; minibatches of 256), four ways, in one run:

* ``written``: :func:`agents.rl.lean_ppo.ppo_gradients`, the backward pass written out;
* ``autograd``: the same loss through autograd, ``loss.backward()`` (what stable-baselines3 does);
* ``func``: ``torch.func.grad`` of the same loss as a function of the parameters;
* ``compiled``: ``torch.compile`` of the ``func`` gradient (the first call, which compiles, is
  not timed; a failure to compile is recorded).

Every variant's gradient is checked against ``written`` first (to 1e-5 relative). Each repeat
times every variant in turn (round robin), so a load change on a shared machine hits them
alike; the figures are medians over the repeats, torch on one thread.

Usage (from the repository root)::

    python -m benchmarks.lean_gradient --out benchmarks/results            # ~1 min
    python -m benchmarks.lean_gradient --out benchmarks/results --quick    # smoke run

Writes ``lean_gradient.json`` and ``lean_gradient.md`` to ``--out``.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from agents.cli.argtypes import positive_int  # noqa: E402  (after the path is set)
from agents.cli.parser import Parser  # noqa: E402

VARIANTS = ("written", "autograd", "func", "compiled")
OBS, ACT, BATCH = 22, 2, 256


def _setup() -> tuple[Any, Any, Any]:
    """A lean policy of the default config's shape, a minibatch, and the loss coefficients."""
    import numpy as np
    import torch
    from gymnasium import spaces

    from agents.rl import lean_ppo as lp

    torch.manual_seed(0)
    policy = lp.LeanMlpPolicy(
        spaces.Box(-10.0, 10.0, (OBS,), np.float32),
        spaces.Box(-1.0, 1.0, (ACT,), np.float32),
        lambda _: 3e-4,
        net_arch=[64, 64],
        activation_fn=torch.nn.Tanh,
        log_std_init=-1.0,
    )
    g = torch.Generator().manual_seed(1)
    obs = torch.randn(BATCH, OBS, generator=g)
    actions = torch.randn(BATCH, ACT, generator=g)
    with torch.no_grad():
        values, log_prob, _ = policy.evaluate_actions(obs, actions)
    batch = lp.Minibatch(
        observations=obs,
        actions=actions,
        old_values=values.flatten() + 0.3 * torch.randn(BATCH, generator=g),
        old_log_prob=log_prob + 0.4 * torch.randn(BATCH, generator=g),
        advantages=torch.randn(BATCH, generator=g),
        returns=torch.randn(BATCH, generator=g),
    )
    return policy, batch, lp.LossCoefficients(0.2, None, 0.0, 0.5, True)


def _loss(policy: Any, params: dict[str, Any], batch: Any, c: Any) -> tuple[Any, Any]:
    """PPO's loss (that of stable_baselines3.PPO.train) as a function of ``params``.

    Returns the loss and what the update logs of it, as :func:`ppo_gradients` returns it.
    """
    import torch
    from torch.func import functional_call

    from agents.rl.lean_ppo import gaussian_entropy, gaussian_log_prob

    def net(prefix_layers: list[tuple[str, Any]], x: Any) -> Any:
        for name, layer in prefix_layers:
            x = functional_call(layer, {k: params[f"{name}.{k}"] for k in ("weight", "bias")}, x)
            x = torch.tanh(x) if name != prefix_layers[-1][0] else x
        return x

    ext = policy.mlp_extractor
    actor = [(f"mlp_extractor.policy_net.{i}", m) for i, m in enumerate(ext.policy_net)]
    critic = [(f"mlp_extractor.value_net.{i}", m) for i, m in enumerate(ext.value_net)]
    actor = [(n, m) for n, m in actor if isinstance(m, torch.nn.Linear)]
    critic = [(n, m) for n, m in critic if isinstance(m, torch.nn.Linear)]
    mean = net([*actor, ("action_net", policy.action_net)], batch.observations)
    values = net([*critic, ("value_net", policy.value_net)], batch.observations)[:, 0]
    log_std = params["log_std"]
    log_prob = gaussian_log_prob(batch.actions, mean, log_std)
    adv = batch.advantages
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    ratio = torch.exp(log_prob - batch.old_log_prob)
    eps = c.clip_range
    policy_loss = -torch.min(adv * ratio, adv * torch.clamp(ratio, 1 - eps, 1 + eps)).mean()
    value_loss = torch.nn.functional.mse_loss(batch.returns, values)
    entropy_loss = -gaussian_entropy(log_std)
    loss = policy_loss + c.ent_coef * entropy_loss + c.vf_coef * value_loss
    log_ratio = log_prob - batch.old_log_prob
    stats = torch.stack(
        [
            policy_loss,
            value_loss,
            entropy_loss,
            ((ratio - 1).abs() > eps).float().mean(),
            ((ratio - 1) - log_ratio).mean(),
            loss,
        ]
    ).detach()
    return loss, stats


def variants() -> dict[str, Callable[[], Any]]:
    """``{name: step}``: each step writes one minibatch gradient into the policy's flat gradient
    buffer (what Adam and the norm clipping read), computes the logged losses, and returns the
    buffer."""
    import torch

    from agents.rl import lean_ppo as lp

    policy, batch, c = _setup()
    flat, grads = lp.GradientBuffer.of(policy)
    params = {n: p.detach() for n, p in policy.named_parameters()}
    names = [n for n, _ in policy.named_parameters()]

    def written() -> Any:
        with torch.no_grad():
            lp.ppo_gradients(policy, batch, c, grads)
        return flat

    def autograd() -> Any:
        live = {n: p.detach().requires_grad_(True) for n, p in policy.named_parameters()}
        loss, _ = _loss(policy, live, batch, c)
        loss.backward()
        with torch.no_grad():
            torch.cat([live[n].grad.reshape(-1) for n in names], out=flat)
        return flat

    grad_fn = torch.func.grad(lambda p: _loss(policy, p, batch, c), has_aux=True)

    def func() -> Any:
        g, _ = grad_fn(params)
        torch.cat([g[n].reshape(-1) for n in names], out=flat)
        return flat

    compiled_fn = torch.compile(grad_fn, dynamic=False)

    def compiled() -> Any:
        g, _ = compiled_fn(params)
        torch.cat([g[n].reshape(-1) for n in names], out=flat)
        return flat

    return {"written": written, "autograd": autograd, "func": func, "compiled": compiled}


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m benchmarks.lean_gradient", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    p.add_argument("--repeats", type=positive_int, default=7)
    p.add_argument("--calls", type=positive_int, default=300, help="gradients per measurement")
    p.add_argument("--quick", action="store_true", help="2 repeats of 20 calls")
    args = p.parse_args(argv)
    if args.quick:
        args.repeats, args.calls = 2, 20
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import numpy as np
    import torch

    from agents.io import atomic_write_json, atomic_write_text

    torch.set_num_threads(1)
    steps = variants()
    reference = steps["written"]().numpy().copy()
    check: dict[str, str] = {}
    first_call_s: dict[str, float] = {}
    for name in VARIANTS[1:]:
        started = time.perf_counter()
        try:
            got = steps[name]().numpy()  # the compiled variant compiles here
        except Exception as exc:  # a compiler missing on this machine, say
            check[name] = f"failed: {type(exc).__name__}: {str(exc).splitlines()[0][:120]}"
            continue
        first_call_s[name] = round(time.perf_counter() - started, 2)
        err = float(np.max(np.abs(got - reference)) / np.max(np.abs(reference)))
        check[name] = "ok" if err < 1e-5 else f"differs (max relative error {err:.1e})"
    timed = ["written", *(n for n in VARIANTS[1:] if check[n] == "ok")]
    raw: dict[str, list[float]] = {n: [] for n in timed}
    for _ in range(args.repeats):
        for name in timed:
            step = steps[name]
            t = time.perf_counter()
            for _ in range(args.calls):
                step()
            raw[name].append(1e6 * (time.perf_counter() - t) / args.calls)
    med = {n: statistics.median(v) for n, v in raw.items()}
    result = {
        "benchmark": "lean_gradient",
        "network": f"{OBS} inputs, [64, 64] tanh, {ACT} actions; minibatch {BATCH}",
        "repeats": args.repeats,
        "calls": args.calls,
        "check_against_written": check,
        "first_call_s": first_call_s,
        "raw_us": raw,
        "median_us": med,
        "over_written": {n: med[n] / med["written"] for n in timed},
        "torch": torch.__version__,
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "load_average_1min_at_end": round(os.getloadavg()[0], 2),
    }
    lines = [
        "# One PPO minibatch gradient: written out, autograd, torch.func, torch.compile",
        "",
        f"{result['network']}; median of {args.repeats} round-robin repeats of {args.calls} "
        f"gradients, torch {torch.__version__} on 1 thread "
        f"(1-min load at the end: {result['load_average_1min_at_end']}).",
        "",
        "| variant | gradient (µs) | / written | first call (s) | gradient as written's |",
        "|---|---|---|---|---|",
    ]
    for name in VARIANTS:
        first = first_call_s.get(name, "-")
        if name in med:
            lines.append(
                f"| {name} | {med[name]:.0f} | {med[name] / med['written']:.2f} | {first} | "
                f"{check.get(name, 'reference')} |"
            )
        else:
            lines.append(f"| {name} | - | - | {first} | {check[name]} |")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "lean_gradient.json", result)
    atomic_write_text(out / "lean_gradient.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
