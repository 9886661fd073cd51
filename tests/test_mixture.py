"""Task-mixture training (``env_mixture``): config checks, the concatenated VecEnv, a tiny run."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import yaml

from agents.rl import config as cfg
from agents.rl.experiment import resolve

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from agents.rl import envs
from agents.rl import training as tr

TRACKING = {
    "kind": "tracking",
    "amplitude": [{"uniform_absolute": [0.0, 1.0]}, {"uniform_absolute": [0.0, 1.0]}],
    "phase": [{"uniform_absolute": [0.0, 6.28]}, {"uniform_absolute": [0.0, 6.28]}],
}

MIXED = {
    "TwoLinkArm-v0": {
        "n_timesteps": 1024,
        "scenario": "random-targets",
        "env_kwargs": {"divergence_penalty": 1000.0},
        "env_mixture": [
            {"name": "setpoints", "n_envs": 2},
            {
                "name": "sines",
                "n_envs": 3,
                "env_kwargs": {
                    "task": TRACKING,
                    "randomization": {"m1": {"uniform_scale": [0.5, 2.0]}},
                },
            },
        ],
        "features": {"error_scales": [0.1], "velocity_scales": [1.0]},
        "eval": {"freq": 640, "episodes": 2, "seed": 123, "scenario": "random-targets"},
        "checkpoint_freq": 640,
        "policy_kwargs": {"net_arch": [8, 8]},
        "n_steps": 64,
        "batch_size": 64,
        "n_epochs": 1,
    }
}


def _mixed(**changes):
    data = copy.deepcopy(MIXED)
    data["TwoLinkArm-v0"].update(changes)
    return data


def test_mixture_sets_n_envs_and_round_trips():
    c = cfg.config_from_dict(MIXED, "mixed")
    assert c.n_envs == 5
    assert [g.name for g in c.env_mixture] == ["setpoints", "sines"]
    experiment = resolve(c)
    groups = experiment.groups
    assert [(g.name, g.n_envs) for g in groups] == [("setpoints", 2), ("sines", 3)]
    # the experiment's env_kwargs reach every group; a group's own override only that group
    assert all(g.env.divergence_penalty == 1000.0 for g in groups)
    assert groups[0].env.randomization is None
    assert groups[1].env.randomization is not None
    assert type(groups[1].env.task).__name__ == "TrackingTask"
    r = experiment.config
    assert r.scenario is None
    assert all(g.scenario is None for g in r.env_mixture)
    assert cfg.config_from_dict(yaml.safe_load(cfg.dump_config(r))) == r
    assert resolve(r).groups == groups


@pytest.mark.parametrize(
    ("mixture", "extra", "match"),
    [
        ([], {}, "non-empty list"),
        ({"n_envs": 2}, {}, "non-empty list"),
        ([{"n_envs": 2, "task": "random"}], {}, r"env_mixture\[0\].*unknown key.*task"),
        ([{"env_kwargs": {}}], {}, "needs n_envs"),
        ([{"n_envs": 0}], {}, "n_envs"),
        ([{"n_envs": 2, "env_kwargs": {"max_torq": 1.0}}], {}, "max_torq"),
        ([{"n_envs": 2, "scenario": "no-such"}], {}, "no-such"),
        ([{"name": "a", "n_envs": 1}, {"name": "a", "n_envs": 1}], {}, "unique"),
        ([{"n_envs": 2}, {"n_envs": 1}], {"n_envs": 4}, "sum of the env_mixture"),
        (
            [{"n_envs": 2}, {"n_envs": 1, "env_kwargs": {"max_torque": 50.0}}],
            {},
            "must share max_torque",
        ),
        ([{"n_envs": 2}, {"n_envs": 1, "env_kwargs": {"dt": 0.02}}], {}, "must share dt"),
    ],
)
def test_bad_mixtures_are_rejected(mixture, extra, match):
    with pytest.raises(cfg.ConfigError, match=match):
        resolve(cfg.config_from_dict(_mixed(env_mixture=mixture, **extra), "bad.yaml"), "bad.yaml")


def test_mixture_arms_are_seeded_as_one_venv():
    """Arm i of the whole gets seed s + i: equal groups replay one plain VecEnv exactly."""
    c = cfg.config_from_dict(_mixed(env_mixture=[{"n_envs": 2}, {"n_envs": 3}]), "same")
    groups = resolve(c).groups
    mixed = envs.make_mixture_venv(groups, seed=11)
    plain = envs.make_base_venv(groups[0].env, 5, seed=11)
    assert mixed.num_envs == 5
    np.testing.assert_array_equal(mixed.reset(), plain.reset())
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = rng.uniform(-1, 1, (5, 2)).astype(np.float32)
        om, rm, dm, _ = mixed.step(a)
        op, rp, dp, _ = plain.step(a)
        np.testing.assert_array_equal(om, op)
        np.testing.assert_array_equal(rm, rp)
        np.testing.assert_array_equal(dm, dp)
    masses = [i["params_m1"] for i in mixed.reset_infos]
    assert masses == [i["params_m1"] for i in plain.reset_infos]
    assert mixed.get_attr("elapsed_steps") == plain.get_attr("elapsed_steps")
    assert len(mixed.get_attr("elapsed_steps", [1, 3])) == 2
    mixed.close()
    plain.close()


def test_mixture_groups_keep_their_own_settings():
    c = cfg.config_from_dict(MIXED, "mixed")
    venv = envs.make_mixture_venv(resolve(c).groups, seed=0)
    venv.reset()
    dqd = []
    for _ in range(20):
        obs, *_ = venv.step(np.zeros((5, 2), dtype=np.float32))
        dqd.append(obs[:, 10:12])
    moving = np.abs(np.array(dqd)).max(axis=(0, 2))
    assert np.all(moving[:2] == 0.0)  # set points: the reference stands still
    assert np.all(moving[2:] > 0.0)  # sinusoids: it moves
    masses = [info["params_m1"] for info in venv.reset_infos]
    assert masses[:2] == [1.0, 1.0]
    assert all(m != 1.0 for m in masses[2:])
    venv.close()


@pytest.mark.slow
def test_tiny_mixture_training_run(tmp_path):
    from agents.policy import load

    out = tmp_path / "run"
    tr.train(cfg.config_from_dict(MIXED, "mixed"), out, seed=3, log=lambda _m: None)
    card = json.loads((out / "run_card.json").read_text())
    assert card["status"] == "finished"
    assert card["num_timesteps"] >= 1024
    saved = cfg.load_config(out / "config.yml")
    assert saved.n_envs == 5
    assert [g.n_envs for g in saved.env_mixture] == [2, 3]
    agent = load(out)
    action, _ = agent.predict(np.zeros((3, 16), dtype=np.float32))
    assert action.shape == (3, 2)


def test_committed_robust_config_is_a_mixture():
    c = cfg.load_config(cfg.default_config_path().parent / "ppo_two_link_arm_robust.yaml")
    names = [g.name for g in c.env_mixture]
    assert names == ["setpoints", "min-jerk", "sinusoids"]
    for group in resolve(c).groups:
        assert group.env.randomization is not None
        assert len(group.env.disturbances) == 2
