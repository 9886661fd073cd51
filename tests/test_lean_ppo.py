"""The lean PPO update (agents.rl.lean_ppo): SB3's loss and gradient, rollouts, fallbacks."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from gymnasium import spaces  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.policies import ActorCriticPolicy  # noqa: E402

from agents.rl import lean_ppo as lp  # noqa: E402
from agents.rl.caps import (  # noqa: E402
    CapsCoefficients,
    RegularizedPPO,
    caps_terms,
    policy_mean,
    successor_rows,
)

OBS, ACT = 7, 2


def _policies(activation=torch.nn.Tanh, net_arch=None, seed=0, **extra):
    """An SB3 ``ActorCriticPolicy`` and a :class:`LeanMlpPolicy` with the same weights."""
    kw = {
        "net_arch": net_arch if net_arch is not None else {"pi": [16, 8], "vf": [12]},
        "activation_fn": activation,
        "log_std_init": -0.5,
        **extra,
    }
    args = (
        spaces.Box(-10.0, 10.0, (OBS,), np.float32),
        spaces.Box(-1.0, 1.0, (ACT,), np.float32),
        lambda _: 1e-3,
    )
    torch.manual_seed(seed)
    ref = ActorCriticPolicy(*args, **kw)
    lean = lp.LeanMlpPolicy(*args, **kw)
    lean.load_state_dict(ref.state_dict())
    return ref, lean


def _batch(policy, n=300, seed=1):
    """A minibatch whose probability ratios fall inside and on both sides of the clip range."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, OBS, generator=g) * 2
    actions = torch.randn(n, ACT, generator=g)
    with torch.no_grad():
        values, log_prob, _ = policy.evaluate_actions(obs, actions)
    return lp.Minibatch(
        observations=obs,
        actions=actions,
        old_values=values.flatten() + 0.3 * torch.randn(n, generator=g),
        old_log_prob=log_prob + 0.4 * torch.randn(n, generator=g),
        advantages=torch.randn(n, generator=g) + 0.2,
        returns=torch.randn(n, generator=g),
    )


def _sb3_loss(policy, batch, c: lp.LossCoefficients):
    """PPO's loss as stable_baselines3.PPO.train computes it, through SB3's own policy."""
    values, log_prob, entropy = policy.evaluate_actions(batch.observations, batch.actions)
    values = values.flatten()
    adv = batch.advantages
    if c.normalize_advantage:
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    ratio = torch.exp(log_prob - batch.old_log_prob)
    eps = c.clip_range
    policy_loss = -torch.min(adv * ratio, adv * torch.clamp(ratio, 1 - eps, 1 + eps)).mean()
    if c.clip_range_vf is None:
        pred = values
    else:
        pred = batch.old_values + torch.clamp(
            values - batch.old_values, -c.clip_range_vf, c.clip_range_vf
        )
    value_loss = torch.nn.functional.mse_loss(batch.returns, pred)
    entropy_loss = -torch.mean(entropy)
    loss = policy_loss + c.ent_coef * entropy_loss + c.vf_coef * value_loss
    return loss, policy_loss, value_loss, entropy_loss, ratio


@pytest.mark.parametrize("activation", [torch.nn.Tanh, torch.nn.ReLU])
@pytest.mark.parametrize("clip_range_vf", [None, 0.1])
@pytest.mark.parametrize(("ent_coef", "normalize"), [(0.0, True), (0.05, False)])
def test_gradients_are_those_of_sb3s_loss_by_autograd(
    activation, clip_range_vf, ent_coef, normalize
):
    ref, lean = _policies(activation)
    batch = _batch(ref)
    c = lp.LossCoefficients(0.2, clip_range_vf, ent_coef, 0.5, normalize)
    loss, policy_loss, value_loss, entropy_loss, ratio = _sb3_loss(ref, batch, c)
    # the batch exercises every branch: ratios clipped above and below, and inside the range
    assert (ratio > 1.2).sum() > 20
    assert (ratio < 0.8).sum() > 20
    assert ((ratio - 1).abs() < 0.2).sum() > 20
    ref.zero_grad()
    loss.backward()
    _, grads = lp.GradientBuffer.of(lean)
    with torch.no_grad():
        stats = lp.ppo_gradients(lean, batch, c, grads)
    for (name, p_ref), p in zip(ref.named_parameters(), lean.parameters(), strict=True):
        np.testing.assert_allclose(
            p.grad.numpy(), p_ref.grad.numpy(), rtol=1e-4, atol=1e-6, err_msg=name
        )
    clip_fraction = ((ratio - 1).abs() > 0.2).float().mean()
    expected = [policy_loss, value_loss, entropy_loss, clip_fraction, loss]
    np.testing.assert_allclose(
        stats[[0, 1, 2, 3, 5]].numpy(), [float(t.detach()) for t in expected], rtol=1e-5, atol=1e-7
    )


def test_a_gradient_check_that_would_catch_a_wrong_sign():
    """The comparison above is not vacuous: a flipped advantage gives other gradients."""
    ref, lean = _policies()
    batch = _batch(ref)
    c = lp.LossCoefficients(0.2, None, 0.0, 0.5, True)
    loss = _sb3_loss(ref, batch, c)[0]
    ref.zero_grad()
    loss.backward()
    flipped = lp.Minibatch(**{**batch.__dict__, "advantages": -batch.advantages})
    _, grads = lp.GradientBuffer.of(lean)
    with torch.no_grad():
        lp.ppo_gradients(lean, flipped, c, grads)
    w_ref = next(ref.mlp_extractor.policy_net.parameters()).grad
    w = next(lean.mlp_extractor.policy_net.parameters()).grad
    assert not np.allclose(w.numpy(), w_ref.numpy(), rtol=1e-2, atol=1e-4)


def test_the_lean_policy_acts_like_sb3s():
    ref, lean = _policies()
    obs = torch.randn(64, OBS) * 3
    with torch.no_grad():
        torch.manual_seed(5)
        a_ref, v_ref, lp_ref = ref(obs)
        torch.manual_seed(5)
        a, v, logp = lean(obs)
        assert torch.equal(a, a_ref)  # the same exploration draw from torch's generator
        assert torch.equal(v, v_ref)
        np.testing.assert_allclose(logp.numpy(), lp_ref.numpy(), rtol=1e-6, atol=1e-6)
        assert torch.equal(lean(obs, deterministic=True)[0], ref(obs, deterministic=True)[0])
        v2, lp2, ent2 = lean.evaluate_actions(obs, a_ref)
        v1, lp1, ent1 = ref.evaluate_actions(obs, a_ref)
        assert torch.equal(v2, v1)
        np.testing.assert_allclose(lp2.numpy(), lp1.numpy(), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(ent2.numpy(), ent1.numpy(), rtol=1e-6)
        assert torch.equal(lean.predict_values(obs), ref.predict_values(obs))


def test_adam_runs_fused_with_sb3s_default_eps_unless_told_otherwise():
    _, lean = _policies()
    group = lean.optimizer.param_groups[0]
    assert group["fused"] is True
    assert group["eps"] == 1e-5
    space = spaces.Box(-1.0, 1.0, (OBS,), np.float32)
    act = spaces.Box(-1.0, 1.0, (ACT,), np.float32)
    given = lp.LeanMlpPolicy(space, act, lambda _: 1e-3, optimizer_kwargs={"weight_decay": 0.1})
    group = given.optimizer.param_groups[0]
    assert group["fused"] is True
    assert group["eps"] == 1e-8
    assert group["weight_decay"] == 0.1
    off = lp.LeanMlpPolicy(space, act, lambda _: 1e-3, optimizer_kwargs={"fused": False})
    assert not off.optimizer.param_groups[0]["fused"]


def test_what_the_lean_update_covers():
    ref, lean = _policies()
    assert lp.lean_update_supported(ref)
    assert lp.lean_update_supported(lean)
    elu, _ = _policies(torch.nn.ELU)
    assert lp.lean_policy_supported(elu)
    assert not lp.lean_update_supported(elu)
    space = spaces.Box(-1.0, 1.0, (OBS,), np.float32)
    act = spaces.Box(-1.0, 1.0, (ACT,), np.float32)
    sde = ActorCriticPolicy(space, act, lambda _: 1e-3, use_sde=True)
    assert not lp.lean_policy_supported(sde)  # it acts through SB3's code ...
    assert lp.lean_update_supported(sde)  # ... and its update is written out
    expln = ActorCriticPolicy(space, act, lambda _: 1e-3, use_sde=True, use_expln=True)
    assert not lp.lean_update_supported(expln)
    discrete = ActorCriticPolicy(space, spaces.Discrete(3), lambda _: 1e-3)
    assert not lp.lean_policy_supported(discrete)


def _venv(seed=0, n_envs=4):
    from agents.rl.config import default_config
    from agents.rl.envs import make_training_venv
    from agents.rl.experiment import resolve

    experiment = resolve(default_config().replace(n_envs=n_envs))
    return make_training_venv(experiment, seed, "native")[0]


def _flat_params(model):
    return torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach().numpy()


_SMALL = {"n_steps": 64, "batch_size": 64, "n_epochs": 3, "policy_kwargs": {"net_arch": [32, 32]}}


def test_one_update_tracks_sb3s_update():
    """Same seed, same env: the same rollout, and after one update the same weights to ~1e-6."""
    # one after the other: each constructor seeds the global RNGs that learn() draws from
    sb3 = PPO("MlpPolicy", _venv(), seed=3, device="cpu", **_SMALL)
    before = _flat_params(sb3)
    sb3.learn(256)
    kw = {**_SMALL, "policy_kwargs": {**_SMALL["policy_kwargs"], "optimizer_kwargs": {}}}
    kw["policy_kwargs"]["optimizer_kwargs"] = {"eps": 1e-5, "fused": False}  # SB3's Adam
    lean = lp.LeanPPO("MlpPolicy", _venv(), seed=3, device="cpu", **kw)
    assert isinstance(lean.policy, lp.LeanMlpPolicy)
    np.testing.assert_array_equal(before, _flat_params(lean))
    lean.learn(256)

    # SB3's update flattened its buffer arm by arm; the lean one reads it in place
    def flat(a):
        return a.swapaxes(0, 1).reshape(len(sb3.rollout_buffer.actions), -1)

    # the same draws of torch's generator; the fused rollout network rounds a little differently
    np.testing.assert_allclose(
        flat(lean.rollout_buffer.actions), sb3.rollout_buffer.actions, rtol=0, atol=1e-5
    )
    np.testing.assert_allclose(
        flat(lean.rollout_buffer.log_probs), sb3.rollout_buffer.log_probs, rtol=0, atol=1e-5
    )
    moved = np.abs(_flat_params(sb3) - before).max()
    diff = np.abs(_flat_params(lean) - _flat_params(sb3)).max()
    assert moved > 1e-3
    assert diff < 2e-6, (moved, diff)
    for key in ("policy_gradient_loss", "value_loss", "entropy_loss", "approx_kl", "loss"):
        a = lean.logger.name_to_value[f"train/{key}"]
        b = sb3.logger.name_to_value[f"train/{key}"]
        assert a == pytest.approx(b, rel=1e-3, abs=1e-6), key


def test_lean_training_is_bit_identical_for_a_seed_and_loads_as_sb3_ppo(tmp_path):
    runs = []
    for _ in range(2):
        model = lp.LeanPPO("MlpPolicy", _venv(seed=11), seed=11, device="cpu", **_SMALL)
        model.learn(512)
        runs.append(_flat_params(model))
    np.testing.assert_array_equal(runs[0], runs[1])
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip", device="cpu")
    np.testing.assert_array_equal(_flat_params(loaded), runs[1])
    obs = np.random.default_rng(0).normal(size=(5, model.observation_space.shape[0]))
    np.testing.assert_array_equal(
        loaded.predict(obs.astype(np.float32), deterministic=True)[0],
        model.predict(obs.astype(np.float32), deterministic=True)[0],
    )


def test_a_policy_outside_the_lean_update_trains_with_sb3s_update():
    kw = {**_SMALL, "policy_kwargs": {"net_arch": [16], "activation_fn": torch.nn.ELU}}
    model = lp.LeanPPO("MlpPolicy", _venv(), seed=0, device="cpu", **kw)
    assert not lp.lean_update_supported(model.policy)
    before = _flat_params(model)
    model.learn(256)
    after = _flat_params(model)
    assert np.isfinite(after).all()
    assert np.abs(after - before).max() > 1e-4
    assert model.logger.name_to_value["train/n_updates"] == 3


@pytest.mark.parametrize(
    ("table", "missing"),
    [("SB3_INTERNALS", ("rollout_buffer", "generator_ready_v3")), ("ATEN_OPS", "tanh_backward_v3")],
)
def test_without_an_internal_it_reads_it_warns_once_and_runs_sb3s_update(
    monkeypatch, table, missing
):
    """An internal the lean update reads that this SB3 (or torch) lacks, a name that no version
    has: the model warns once and trains with SB3's own update, bit for bit."""
    import types

    def run(lean_update: bool):
        model = lp.LeanPPO("MlpPolicy", _venv(), seed=5, device="cpu", **_SMALL)
        if not lean_update:
            model.train = types.MethodType(PPO.train, model)  # SB3's update, explicitly
        model.learn(512)  # two updates
        return _flat_params(model)

    lean = run(lean_update=True)
    sb3 = run(lean_update=False)
    monkeypatch.setattr(lp, table, (*getattr(lp, table), missing))
    with pytest.warns(lp.LeanUpdateUnavailable) as caught:
        fallback = run(lean_update=True)
    ours = [w for w in caught if issubclass(w.category, lp.LeanUpdateUnavailable)]
    assert len(ours) == 1  # once per model, not once per update (the env may warn too)
    text = str(ours[0].message)
    assert "\n" not in text
    assert (missing[1] if isinstance(missing, tuple) else missing) in text
    np.testing.assert_array_equal(fallback, sb3)
    assert not np.array_equal(lean, sb3)  # the lean update rounds differently: not vacuous


def test_adam_is_fused_only_where_this_torch_has_the_kernel(monkeypatch):
    lean = _policies()[1]
    assert lean.optimizer.defaults.get("fused") == lp.fused_adam_available()
    monkeypatch.setattr(lp, "fused_adam_available", lambda device="cpu": False)  # torch < 2.4
    lean = _policies()[1]
    assert not lean.optimizer.defaults.get("fused")
    model = lp.LeanPPO("MlpPolicy", _venv(), seed=0, device="cpu", **_SMALL)
    before = _flat_params(model)
    model.learn(256)
    assert not model.policy.optimizer.defaults.get("fused")
    assert np.abs(_flat_params(model) - before).max() > 1e-4


def test_the_gradient_buffer_follows_the_parameters():
    lean = _policies()[1].double()
    flat, grads = lp.GradientBuffer.of(lean)
    assert flat.dtype == torch.float64
    for p in lean.parameters():
        assert p.grad.device == p.device == flat.device
        assert p.grad.data_ptr() == grads[id(p)].data_ptr()


@pytest.fixture
def train_config(tiny_ppo):
    """The shared tiny config with 4 arms, 512 steps and 2 epochs."""
    return tiny_ppo(n_envs=4, n_timesteps=512, eval={"freq": 256}, checkpoint_freq=256, n_epochs=2)


def test_ppo_update_is_a_validated_config_key(train_config):
    from agents.rl.config import ConfigError, config_from_dict

    assert config_from_dict(train_config).ppo_update == "lean"
    body = {**train_config["TwoLinkArm-v0"], "ppo_update": "sb3"}
    config = config_from_dict({"TwoLinkArm-v0": body})
    assert config.ppo_update == "sb3"
    assert config_from_dict(config.to_dict()).ppo_update == "sb3"
    with pytest.raises(ConfigError, match=r"ppo_update: expected one of \['lean', 'sb3'\]"):
        config_from_dict({"TwoLinkArm-v0": {**body, "ppo_update": "fast"}})
    assert lp.ppo_class("lean") is lp.LeanPPO
    assert lp.ppo_class("sb3") is RegularizedPPO  # stable-baselines3's PPO and its update
    assert issubclass(RegularizedPPO, PPO)
    with pytest.raises(ValueError, match="ppo_update must be 'lean' or 'sb3'"):
        lp.ppo_class("fast")


@pytest.mark.parametrize(
    ("update", "policy"), [("lean", "LeanMlpPolicy"), ("sb3", "ActorCriticPolicy")]
)
def test_train_runs_the_update_its_config_names_and_resumes_with_it(
    tmp_path, update, policy, train_config
):
    import json

    import agents
    from agents.rl import training
    from agents.rl.config import config_from_dict

    config = config_from_dict(
        {"TwoLinkArm-v0": {**train_config["TwoLinkArm-v0"], "ppo_update": update}}
    )
    run = training.train(config, tmp_path / "run", seed=0, log=lambda _: None)
    model = PPO.load(run / "model.zip", device="cpu")
    assert type(model.policy).__name__ == policy
    card = json.loads((run / "run_card.json").read_text())
    assert card["settings"]["TwoLinkArm-v0"]["ppo_update"] == update
    training.resume(run, timesteps=768, log=lambda _: None)
    assert type(PPO.load(run / "model.zip", device="cpu").policy).__name__ == policy
    assert agents.load(run).meta.num_timesteps == 768


@pytest.mark.slow
def test_lean_and_sb3_updates_agree_along_a_training_run():
    """On the default config, at each of the first five updates of a lean training run, one lean
    update and one SB3 update from the same state (weights, Adam, NumPy RNG) agree to rounding."""
    import copy
    import types

    from agents.rl.config import default_config
    from agents.rl.envs import make_training_venv
    from agents.rl.experiment import resolve

    experiment = resolve(default_config())
    venv, _ = make_training_venv(experiment, 4, "native")
    model = lp.LeanPPO("MlpPolicy", venv, seed=4, device="cpu", **experiment.ppo_kwargs)
    lean_train = model.train
    checked = []

    def train_and_compare():
        state = copy.deepcopy(model.policy.state_dict())
        adam = copy.deepcopy(model.policy.optimizer.state_dict())
        rng = np.random.get_state()  # noqa: NPY002  (SB3's buffer draws from it)
        before = _flat_params(model)
        lean_train()
        lean = _flat_params(model)
        model.policy.load_state_dict(state)
        model.policy.optimizer.load_state_dict(adam)
        np.random.set_state(rng)  # noqa: NPY002
        # SB3's own update, with SB3's own evaluate_actions (torch.distributions, autograd)
        model.policy.evaluate_actions = types.MethodType(
            ActorCriticPolicy.evaluate_actions, model.policy
        )
        PPO.train(model)
        del model.policy.evaluate_actions
        checked.append((np.abs(lean - before).max(), np.abs(lean - _flat_params(model)).max()))

    model.train = train_and_compare
    model.learn(5 * 4096)
    assert len(checked) == 5
    for moved, diff in checked:
        assert moved > 1e-2
        assert diff < 2e-6, checked


@pytest.mark.parametrize("activation", [torch.nn.Tanh, torch.nn.ELU])
def test_a_rollout_acts_through_one_fused_network_like_the_two(activation):
    _, lean = _policies(activation, net_arch=[32, 16])
    obs = torch.randn(50, OBS) * 3
    with torch.no_grad():
        separate = lean(obs, deterministic=True)
        values = lean.predict_values(obs)
        with lean.fixed_weights():
            assert lean._fused is not None
            fused = lean(obs, deterministic=True)
            fused_values = lean.predict_values(obs)
        assert lean._fused is None
    for a, b in zip(fused, separate, strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(fused_values.numpy(), values.numpy(), rtol=1e-5, atol=1e-6)
    # actor and critic of different depths stay two networks
    _, uneven = _policies(activation, net_arch={"pi": [16, 8], "vf": [12]})
    with uneven.fixed_weights():
        assert uneven._fused is None


# --------------------------------------------------------------------------- gSDE and CAPS


def _caps_batch(batch, caps, seed=2):
    """Successors (a third of them missing) and perturbed states for ``batch``."""
    g = torch.Generator().manual_seed(seed)
    obs = batch.observations
    return lp.CapsBatch(
        next_observations=obs + 0.3 * torch.randn(obs.shape, generator=g),
        next_valid=torch.rand(len(obs), generator=g) > 0.33,
        noisy_observations=obs + caps.sigma * torch.randn(obs.shape, generator=g),
        coefficients=caps,
    )


@pytest.mark.parametrize(
    ("sde", "caps"),
    [
        ({"use_sde": True}, None),
        ({"use_sde": True, "full_std": False}, None),
        ({}, CapsCoefficients(0.7, 0.4, 0.05)),
        ({"use_sde": True}, CapsCoefficients(0.0, 1.5, 0.2)),
        ({}, CapsCoefficients(2.0, 0.0, 0.05)),
    ],
)
@pytest.mark.parametrize("ent_coef", [0.0, 0.05])
def test_gsde_and_caps_gradients_are_those_of_the_regularized_loss_by_autograd(sde, caps, ent_coef):
    """gSDE's log-density and entropy, and PPO's loss + λ_T L_T + λ_S L_S, by autograd."""
    ref, lean = _policies(**sde)
    batch = _batch(ref)
    c = lp.LossCoefficients(0.2, 0.1, ent_coef, 0.5, True)
    loss, *_ = _sb3_loss(ref, batch, c)
    terms = None
    if caps is not None:
        terms = _caps_batch(batch, caps)
        temporal, spatial = caps_terms(
            policy_mean(ref, batch.observations),
            policy_mean(ref, terms.next_observations),
            terms.next_valid,
            policy_mean(ref, terms.noisy_observations),
        )
        loss = loss + caps.temporal * temporal + caps.spatial * spatial
    ref.zero_grad()
    loss.backward()
    _, grads = lp.GradientBuffer.of(lean)
    with torch.no_grad():
        stats = lp.ppo_gradients(lean, batch, c, grads, terms)
    for (name, p_ref), p in zip(ref.named_parameters(), lean.parameters(), strict=True):
        np.testing.assert_allclose(
            p.grad.numpy(), p_ref.grad.numpy(), rtol=1e-4, atol=1e-6, err_msg=name
        )
    if caps is not None:
        np.testing.assert_allclose(stats[6:].numpy(), [temporal.item(), spatial.item()], rtol=1e-5)
        # not vacuous: without the terms the actor's gradient is another
        _, plain = lp.GradientBuffer.of(lean)
        with torch.no_grad():
            lp.ppo_gradients(lean, batch, c, plain)
        w = lean.mlp_extractor.policy_net[0].weight
        w_ref = ref.mlp_extractor.policy_net[0].weight.grad
        assert not np.allclose(w.grad.numpy(), w_ref.numpy(), rtol=1e-2, atol=1e-4)


def test_caps_terms_follow_their_definition():
    """L_T over the rows with a successor only, L_S over all; both Euclidean distances."""
    mean = torch.tensor([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])
    nxt = torch.tensor([[3.0, 4.0], [1.0, 1.0], [100.0, 0.0]])
    valid = torch.tensor([True, True, False])
    noisy = torch.tensor([[0.0, 1.0], [1.0, 3.0], [2.0, 0.0]])
    temporal, spatial = caps_terms(mean, nxt, valid, noisy)
    assert temporal.item() == pytest.approx((5.0 + 0.0) / 2)
    assert spatial.item() == pytest.approx((1.0 + 2.0 + 0.0) / 3)
    none = caps_terms(mean, nxt, torch.zeros(3, dtype=torch.bool), noisy)[0]
    assert none.item() == 0.0


def test_a_rows_successor_is_the_same_arms_next_step_in_the_same_episode():
    # 4 steps of 2 arms; arm 1 starts an episode at step 2
    starts = np.array([[1, 1], [0, 0], [0, 1], [0, 0]], dtype=np.float32)
    successor, valid = successor_rows(starts)
    # flat rows: arm 0 steps 0-3 are rows 0-3, arm 1 steps 0-3 are rows 4-7
    np.testing.assert_array_equal(successor, [1, 2, 3, 3, 5, 6, 7, 7])
    np.testing.assert_array_equal(valid, [True, True, True, False, True, False, True, False])


_CAPS = CapsCoefficients(0.5, 0.5, 0.1)


def _one_update(cls, seed=3, **kw):
    """``cls`` on the default env after one rollout and update (``learn(256)``)."""
    kw = {**_SMALL, **kw}
    pk = {**_SMALL["policy_kwargs"], **kw.pop("policy_kwargs", {})}
    if cls is lp.LeanPPO:
        pk["optimizer_kwargs"] = {"eps": 1e-5, "fused": False}  # SB3's Adam
    model = cls("MlpPolicy", _venv(), seed=seed, device="cpu", policy_kwargs=pk, **kw)
    before = _flat_params(model)
    model.learn(256)
    return model, before


@pytest.mark.parametrize(
    ("kw", "caps"),
    [({"use_sde": True}, None), ({}, _CAPS), ({"use_sde": True, "sde_sample_freq": 8}, _CAPS)],
)
def test_one_lean_update_tracks_sb3s_update_with_gsde_and_caps(kw, caps):
    """The same rollout; after one update (SB3's with the CAPS terms through autograd, and the
    lean one written out) the same weights to ~1e-6."""
    sb3, before = _one_update(RegularizedPPO, caps=caps, **kw)
    lean, lean_before = _one_update(lp.LeanPPO, caps=caps, **kw)
    np.testing.assert_array_equal(before, lean_before)
    assert lp.lean_update_supported(lean.policy)
    moved = np.abs(_flat_params(sb3) - before).max()
    diff = np.abs(_flat_params(lean) - _flat_params(sb3)).max()
    assert moved > 1e-3
    assert diff < 2e-6, (moved, diff)
    if caps is not None:
        for key in ("caps_temporal", "caps_spatial"):
            a = lean.logger.name_to_value[f"train/{key}"]
            b = sb3.logger.name_to_value[f"train/{key}"]
            assert a == pytest.approx(b, rel=1e-4), key
            assert a > 0


def test_caps_change_the_update_and_without_them_it_is_sb3s_own():
    plain, _ = _one_update(PPO)
    unregularized, _ = _one_update(RegularizedPPO, caps=CapsCoefficients(0.0, 0.0, 0.1))
    np.testing.assert_array_equal(_flat_params(unregularized), _flat_params(plain))
    assert type(unregularized.rollout_buffer).__name__ == "RolloutBuffer"
    regularized, _ = _one_update(RegularizedPPO, caps=_CAPS)
    assert np.abs(_flat_params(regularized) - _flat_params(plain)).max() > 1e-4


def test_caps_are_saved_with_the_model(tmp_path):
    model, _ = _one_update(lp.LeanPPO, caps=_CAPS)
    model.save(tmp_path / "model.zip")
    loaded = lp.LeanPPO.load(tmp_path / "model.zip", env=_venv(), device="cpu")
    assert loaded.caps == _CAPS
    assert type(loaded.rollout_buffer).__name__ == "IndexedRolloutBuffer"
    loaded.learn(256, reset_num_timesteps=False)
    assert loaded.logger.name_to_value["train/caps_spatial"] > 0


def test_caps_coefficients_are_checked():
    with pytest.raises(ValueError, match="sigma > 0"):
        CapsCoefficients(0.1, 0.1, 0.0)
    with pytest.raises(ValueError, match="temporal >= 0"):
        CapsCoefficients(-0.1, 0.1, 0.1)
