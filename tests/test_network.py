"""The NumPy action network (agents.policy.network): SB3's actions, any batch size, no torch."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.policy import load
from agents.policy import network as nw
from agents.policy.network import NETWORK_FILE
from agents.policy.sb3 import export_network, network_from_sb3

ROOT = Path(__file__).resolve().parents[1]


def _sb3_policy(activation: str, net_arch):
    """A freshly initialized SB3 MlpPolicy (7 inputs, 2 actions), seeded."""
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.policies import ActorCriticPolicy

    from agents.policy.activations import ACTIVATIONS

    torch.manual_seed(0)
    return ActorCriticPolicy(
        spaces.Box(-10.0, 10.0, (7,), np.float32),
        spaces.Box(-1.0, 1.0, (2,), np.float32),
        lambda _: 1e-3,
        net_arch=net_arch,
        activation_fn=getattr(torch.nn, ACTIVATIONS[activation].torch_class),
    )


@pytest.mark.parametrize("activation", ["tanh", "relu", "elu", "leaky_relu", "gelu", "silu"])
def test_network_gives_the_sb3_policys_deterministic_action(activation):
    import torch

    policy = _sb3_policy(activation, {"pi": [32, 16], "vf": [8]})
    with torch.no_grad():  # larger weights than at init, so the activations' tails matter
        for p in policy.parameters():
            p.mul_(3.0)
    net = network_from_sb3(policy)
    assert net.activation == activation
    assert [w.shape for w in net.weights] == [(32, 7), (16, 32), (2, 16)]
    x = np.random.default_rng(1).normal(0, 2, (1000, 7)).astype(np.float32)
    with torch.no_grad():
        ref = policy.get_distribution(torch.from_numpy(x)).get_actions(deterministic=True)
    np.testing.assert_allclose(net(x), ref.numpy(), rtol=0, atol=2e-5)


def test_an_action_does_not_depend_on_the_rest_of_the_batch():
    net = network_from_sb3(_sb3_policy("tanh", [64, 64]))
    x = np.random.default_rng(2).normal(0, 1, (777, 7)).astype(np.float32)
    batch = net(x)
    one_by_one = np.concatenate([net(x[i : i + 1]) for i in range(len(x))])
    assert np.array_equal(batch, one_by_one)
    assert np.array_equal(net(x[100:613]), batch[100:613])


def test_compiled_product_rounds_like_the_numpy_one():
    rng = np.random.default_rng(3)
    x = rng.normal(0, 1, (300, 40)).astype(np.float32)
    w_t = rng.normal(0, 1, (40, 64)).astype(np.float32)
    b = rng.normal(0, 1, 64).astype(np.float32)
    assert np.array_equal(nw.affine(x, w_t, b), nw._affine_ordered(x, w_t, b))
    np.testing.assert_allclose(nw.affine(x, w_t, b), x @ w_t + b, rtol=1e-5, atol=1e-4)


def test_network_file_round_trip_and_errors(tmp_path):
    net = network_from_sb3(_sb3_policy("relu", [8]))
    mean, var = np.arange(7.0), np.full(7, 2.0)
    path = tmp_path / NETWORK_FILE
    path.write_bytes(nw.network_bytes(net, mean, var))
    back, m2, v2 = nw.read_network(path)
    assert back.activation == "relu"
    assert all(np.array_equal(a, b) for a, b in zip(back.weights, net.weights, strict=True))
    assert np.array_equal(m2, mean)
    assert np.array_equal(v2, var)

    arrays = dict(np.load(path))
    del arrays["bias_1"]
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=r"policy\.npz.*lacks array 'bias_1'"):
        nw.read_network(path)
    path.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match=r"cannot read network file"):
        nw.read_network(path)


def test_network_refuses_layers_that_do_not_chain():
    w = (np.zeros((4, 3), np.float32), np.zeros((2, 5), np.float32))
    b = (np.zeros(4, np.float32), np.zeros(2, np.float32))
    with pytest.raises(ValueError, match="layer 1 takes 5 inputs, layer 0 gives 4"):
        nw.PolicyNetwork(w, b, "tanh")
    with pytest.raises(ValueError, match="activation must be one of"):
        nw.PolicyNetwork(w[:1], b[:1], "sigmoid")


def test_folder_without_network_file_is_read_through_sb3_only_when_trusted(tmp_path):
    folder = tmp_path / "agent"
    shutil.copytree(ROOT / "agents" / "shipped" / "ppo", folder)
    (folder / NETWORK_FILE).unlink()
    with pytest.raises(FileNotFoundError, match=r"has no policy\.npz.*export-policy"):
        load(folder)
    obs = np.random.default_rng(4).normal(0, 1, (50, 16)).astype(np.float32)
    via_sb3 = load(folder, trust_pickle=True).predict(obs)[0]
    export_network(folder)
    shipped = (ROOT / "agents" / "shipped" / "ppo" / NETWORK_FILE).read_bytes()
    assert (folder / NETWORK_FILE).read_bytes() == shipped  # the export is what train wrote
    assert (folder / NETWORK_FILE).is_file()
    assert np.array_equal(load(folder).predict(obs)[0], via_sb3)
    assert np.array_equal(load("ppo").predict(obs)[0], via_sb3)


def test_sampling_is_refused_with_a_clear_error():
    with pytest.raises(ValueError, match="deterministic=False is not supported"):
        load("ppo").predict(np.zeros(16, np.float32), deterministic=False)


@pytest.mark.slow
def test_shipped_agents_act_without_torch_or_sb3():
    code = (
        "import sys\n"
        "sys.modules['torch'] = None\n"
        "sys.modules['stable_baselines3'] = None\n"
        "import numpy as np, agents\n"
        "for name in ('ppo', 'ppo-robust', 'ppo-smooth', 'sac-robust'):\n"
        "    a, _ = agents.load(name).predict(np.zeros((3, 16), np.float32))\n"
        "    assert a.shape == (3, 2) and np.isfinite(a).all()\n"
        "print('ok')\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
