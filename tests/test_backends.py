"""Episode blocks, merging, shard plans and the backend flags (no Ray needed)."""

import dataclasses
import itertools
import json
import subprocess
import sys

import numpy as np
import pytest

import baselines
from agents.cli import app as cli
from agents.eval.backends import LocalBackend, job_cost, job_steps, open_backend
from agents.eval.engine import FIRST_EPISODES, episode_block, evaluate, evaluate_blocks
from agents.eval.jobs import EvalJob
from agents.eval.results import merge_results
from agents.eval.stats import bootstrap
from baselines.factory import MPC_STEP_COST
from two_link_env.scenarios import get_scenario


def short(name="random-masses", episodes=23, duration=0.4):
    return dataclasses.replace(get_scenario(name), episodes=episodes, duration=duration)


def assert_same_result(a, b):
    assert a.policy == b.policy
    assert a.scenario == b.scenario
    assert a.max_torque == b.max_torque
    assert a.metric_options == b.metric_options
    for name in ("seeds", "steps", "returns", "diverged"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype
        assert x.tobytes() == y.tobytes(), name
    assert list(a.metrics) == list(b.metrics)
    for name in a.metrics:
        assert a.metrics[name].dtype == b.metrics[name].dtype
        assert a.metrics[name].tobytes() == b.metrics[name].tobytes(), name
    assert list(a.trajectories) == list(b.trajectories)
    for i, t in a.trajectories.items():
        u = b.trajectories[i]
        assert t.table(i).tobytes() == u.table(i).tobytes()
        assert (t.seed, t.params, t.episode_return, t.diverged) == (
            u.seed,
            u.params,
            u.episode_return,
            u.diverged,
        )


@pytest.mark.parametrize("mode", ["first", "all", "none"])
@pytest.mark.parametrize("cuts", [(0, 23), (0, 7, 15, 23), (0, 1, 2, 11, 12, 23)])
def test_merged_blocks_equal_one_run_bitwise(mode, cuts):
    scenario = short()
    whole = evaluate("smc-bl", scenario, trajectories=mode)
    blocks = [(scenario, lo, hi) for lo, hi in itertools.pairwise(cuts)]
    merged = merge_results(evaluate_blocks("smc-bl", blocks, trajectories=mode), scenario)
    assert_same_result(merged, whole)
    expect = {"first": list(range(FIRST_EPISODES)), "all": list(range(23)), "none": []}
    assert list(merged.trajectories) == expect[mode]


def test_a_block_holds_the_episodes_of_its_range():
    scenario = short(episodes=9)
    block = episode_block(scenario, 4, 7)
    assert block.seeds() == scenario.seeds()[4:7]
    [part] = evaluate_blocks("pid", [(scenario, 4, 7)], trajectories="all")
    assert sorted(part.trajectories) == [4, 5, 6]
    assert part.trajectories[4].seed == scenario.seed + 4


@pytest.mark.parametrize(("lo", "hi"), [(-1, 3), (3, 3), (0, 10), (5, 2)])
def test_bad_block_ranges_are_refused(lo, hi):
    with pytest.raises(ValueError, match="lo, hi"):
        episode_block(short(episodes=9), lo, hi)


def test_merge_refuses_missing_or_reordered_blocks():
    scenario = short(episodes=6)
    a, b, c = evaluate_blocks("pid", [(scenario, 0, 2), (scenario, 2, 4), (scenario, 4, 6)])
    with pytest.raises(ValueError, match="cover the episodes"):
        merge_results([a, c], scenario)
    with pytest.raises(ValueError, match="cover the episodes"):
        merge_results([b, a, c], scenario)
    with pytest.raises(ValueError, match="at least one"):
        merge_results([], scenario)
    [other] = evaluate_blocks("smc", [(scenario, 2, 4)])
    with pytest.raises(ValueError, match="one policy"):
        merge_results([a, other, c], scenario)


def test_local_backend_is_evaluate():
    scenario = short(episodes=5)
    [[result]] = LocalBackend().run([EvalJob("pid", (scenario,), "first")])
    assert_same_result(result, evaluate("pid", scenario, trajectories="first"))


@pytest.mark.slow
def test_worker_processes_give_the_numbers_of_this_process():
    jobs = [
        EvalJob("pid", (short("random-masses", 9), short("thesis-heavy", 1)), "first"),
        EvalJob("smc-bl", (short("random-targets", 12),), "all"),
        EvalJob("ctc", (short("thesis-disturbance", 1),), "none"),
    ]
    here = LocalBackend(1).run(jobs)
    seen = []
    pool = LocalBackend(2)
    there = pool.run(jobs, on_progress=seen.append)
    assert pool.last_workers == 2
    assert sorted(seen) == sorted(job.episodes() for job in jobs)
    for a, b in zip(here, there, strict=True):
        for x, y in zip(a, b, strict=True):
            assert_same_result(x, y)
            assert "_summary" in y.__dict__  # intervals computed in the worker
            assert json.dumps(y.summary(), sort_keys=True) == json.dumps(
                x.summary(), sort_keys=True
            )


def test_workers_are_checked_and_auto_skips_small_work():
    for bad in (0, -1, "two", True, 1.5):
        with pytest.raises(ValueError, match="workers must be 'auto' or an integer >= 1"):
            LocalBackend(bad)
    tiny = [EvalJob("pid", (short(episodes=2),)) for _ in range(3)]
    assert LocalBackend("auto").workers_for(tiny) == 1
    assert LocalBackend(4).workers_for(tiny) == 3  # never more workers than jobs
    only_local = pytest.raises(ValueError, match="workers is only used with backend 'local'")
    with only_local, open_backend("ray", workers=2):
        pass


def test_a_policy_that_cannot_reach_a_worker_is_a_clear_error():
    class Local:  # defined in a function: pickle cannot find it by name
        max_torque = (200.0, 200.0)

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(obs), 2), np.float32), state

        def reset(self):
            pass

    jobs = [EvalJob(Local(), (short(episodes=2),)) for _ in range(2)]
    with pytest.raises(TypeError, match=r"cannot be sent .*give it by name"):
        LocalBackend(2).run(jobs)


def test_workers_flag_is_checked_at_the_command_line(tmp_path, capsys):
    out = tmp_path / "c"
    for argv, message in (
        (["--workers", "0"], "expected 'auto' or an integer >= 1, got '0'"),
        (["--workers", "2", "--backend", "ray"], "--workers needs --backend local"),
    ):
        try:
            code = cli.main(["compare", "--policies", "pid", "--out", str(out), *argv])
        except SystemExit as exc:  # argparse's own usage error
            code = exc.code
        assert code == 2
        err = capsys.readouterr().err
        assert message in err
        assert not out.exists()


def test_local_backend_takes_no_ray_options():
    with pytest.raises(ValueError, match="address"), open_backend("local", address="auto"):
        pass
    with pytest.raises(ValueError, match="backend"), open_backend("slurm"):
        pass


def test_iqm_is_the_mean_of_the_middle_half():
    values = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0]
    assert bootstrap(values, "iqm").value == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))


@pytest.mark.slow
def test_local_backend_never_imports_ray(tmp_path):
    code = (
        "import sys\n"
        "from agents.cli import app\n"
        f"code = app.main(['evaluate', '--policy', 'pid', '--scenario', 'thesis-nominal', "
        f"'--out', {str(tmp_path / 'ev')!r}, '-q', '--no-progress'])\n"
        "assert code == 0\n"
        "assert 'ray' not in sys.modules, 'ray imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_ray_options_need_the_ray_backend(tmp_path, capsys):
    code = cli.main(
        [
            "evaluate",
            "--policy",
            "pid",
            "--scenario",
            "thesis-nominal",
            "--out",
            str(tmp_path / "ev"),
            "--shard-episodes",
            "3",
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "--shard-episodes needs --backend ray" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "ev").exists()


@pytest.mark.parametrize("old", ["auto", "native", "dummy"])
@pytest.mark.parametrize("command", ["train", "sweep"])
def test_the_old_backend_spelling_names_vec_env(old, command, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main([command, "--backend", old, "--out", "x"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"--vec-env {old}" in err
    assert len(err.strip().splitlines()) == 1


def test_missing_ray_is_a_one_line_usage_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails as if not installed
    out = tmp_path / "sw"
    code = cli.main(
        [
            "sweep",
            "--policies",
            "pid",
            "--mass-scales",
            "1",
            "--amplitudes",
            "0",
            "--backend",
            "ray",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert 'pip install "two-link-arm[ray]"' in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left


def test_missing_ray_for_train_seeds(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)
    out = tmp_path / "seeds"
    code = cli.main(["train", "--seeds", "0", "1", "--backend", "ray", "--out", str(out)])
    assert code == 2
    assert 'pip install "two-link-arm[ray]"' in capsys.readouterr().err
    assert not out.exists()


def test_parse_seeds():
    from agents.rl.multiseed import parse_seeds

    assert parse_seeds(["0-4"]) == [0, 1, 2, 3, 4]
    assert parse_seeds(["3", "1", "7-8"]) == [3, 1, 7, 8]
    for bad, match in [
        (["4-2"], "backwards"),
        (["x"], "expected"),
        (["1", "0-2"], "more than"),
        ([], "at least one"),
    ]:
        with pytest.raises(ValueError, match=match):
            parse_seeds(bad)


def _card(seed, successes, ttc):
    evaluations = [
        {"num_timesteps": 100 * (i + 1), "success_rate": s, "wall_time_s": 1.0 * i}
        for i, s in enumerate(successes)
    ]
    best = max(evaluations, key=lambda e: e["success_rate"])
    return {
        "seed": seed,
        "status": "finished",
        "num_timesteps": 100 * len(successes),
        "wall_time_s": 9.0,
        "evaluations": evaluations,
        "best": best,
        "time_to_competence": None if ttc is None else {"num_timesteps": ttc, "wall_time_s": 2.0},
        "settings": {"TwoLinkArm-v0": {"eval": {"success_threshold": 0.9}}},
    }


def test_summary_of_a_folder_of_seed_runs(tmp_path, capsys):
    cards = {0: _card(0, [0.2, 0.95, 0.9], 200), 1: _card(1, [0.1, 0.3], None),
             5: _card(5, [0.5, 1.0], 200)}  # fmt: skip
    for seed, card in cards.items():
        (tmp_path / f"seed_{seed}").mkdir()
        (tmp_path / f"seed_{seed}" / "run_card.json").write_text(json.dumps(card))
    (tmp_path / "seed_9").mkdir()  # no run card: not a run
    assert cli.main(["train", "--summarize", str(tmp_path), "-q"]) == 0
    summary = json.loads((tmp_path / "seeds.json").read_text())
    rows = {r["seed"]: r for r in summary["seeds"]}
    assert sorted(rows) == [0, 1, 5]
    assert rows[0]["final_success"] == 0.9
    assert rows[0]["best_success"] == 0.95
    assert rows[1]["time_to_competence_steps"] is None
    agg = summary["aggregate"]
    assert agg["final_success"]["median"]["value"] == 0.9
    assert agg["best_success"]["n"] == 3
    assert agg["time_to_competence_steps"]["median"]["value"] == 200
    assert agg["reached_competence"] == 2
    md = (tmp_path / "seeds.md").read_text()
    assert "2 of 3 seeds reached competence" in md
    assert "never" in md


def test_summary_of_a_folder_without_seed_runs(tmp_path, capsys):
    assert cli.main(["train", "--summarize", str(tmp_path)]) == 2
    assert "no seed_K/" in capsys.readouterr().err


@pytest.mark.slow
def test_local_seeds_run_in_turn_and_resume_after_an_interrupt(tmp_path, tiny_ppo):
    from agents.rl import multiseed
    from agents.rl.config import config_from_dict
    from agents.rl.training import TrainingInterrupted

    config = config_from_dict(tiny_ppo(), "tiny")
    out = tmp_path / "seeds"

    def interrupt_seed_1(msg):
        if "seed 1 ->" in msg:
            interrupt_seed_1.armed = True
        if getattr(interrupt_seed_1, "armed", False) and "[eval] steps=128" in msg:
            raise KeyboardInterrupt

    with pytest.raises(TrainingInterrupted) as exc:
        multiseed.train_seeds(config, out, [0, 1], log=interrupt_seed_1, command=["test"])
    assert exc.value.run_dir == out
    assert json.loads((out / "seed_0" / "run_card.json").read_text())["status"] == "finished"
    assert json.loads((out / "seed_1" / "run_card.json").read_text())["status"] == "interrupted"
    assert not (out / "seeds.json").exists()
    finished = (out / "seed_0" / "run_card.json").read_text()
    code = cli.main(["train", "--resume", str(out), "-q"])
    assert code == 0
    assert (out / "seed_0" / "run_card.json").read_text() == finished
    card = json.loads((out / "seed_1" / "run_card.json").read_text())
    assert (card["status"], card["num_timesteps"], len(card["resumed"])) == ("finished", 256, 1)
    summary = json.loads((out / "seeds.json").read_text())
    assert [r["status"] for r in summary["seeds"]] == ["finished", "finished"]
    with pytest.raises(Exception, match="not empty"):
        multiseed.train_seeds(config, out, [0], log=lambda _m: None)


def test_the_shipped_search_space_applies_to_the_shipped_config():
    from pathlib import Path

    from agents.rl import search_space
    from agents.rl.config import default_config

    path = Path(__file__).parents[1] / "agents" / "configs" / "search_spaces" / "ppo.yaml"
    space = search_space.load_space(path)
    assert "policy_kwargs.net_arch" in {d.key for d in space.dimensions}
    [point] = space.initial
    config = search_space.apply_settings(default_config(), point)
    assert config.policy_kwargs.net_arch == [64, 64]
    assert config.shaping.precision_weight == 0.5
    assert space.decode(space.initial_points()[0]) == point


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"space": {"gamma": {"normal": [0, 1]}}}, "unknown distribution"),
        ({"space": {"gamma": {"uniform": [1, 0]}}}, "LOW < HIGH"),
        ({"space": {"lr": {"loguniform": [0, 1]}}}, "LOW > 0"),
        ({"space": {"n": {"int": [1.5, 3]}}}, "integer bounds"),
        ({"space": {"a": {"choice": []}}}, "non-empty list"),
        ({"space": {"a": {"choice": [1]}}, "initial": [{"b": 1}]}, "not in space"),
        ({"space": {"a": {"choice": [1]}}, "initial": [{"a": 2}]}, "not one of"),
        ({"space": {"a": {"choice": [1]}}, "grid": 1}, "unknown key"),
    ],
)
def test_bad_search_spaces_name_the_problem(data, match):
    from agents.rl import search_space

    with pytest.raises(search_space.SearchSpaceError, match=match):
        search_space.space_from_dict(data, "space.yaml")


def test_a_pool_starts_the_mpcs_first():
    """Their solves make an MPC's job about six PID jobs: started last, one would keep a worker
    busy after the others are done (the default compare took 74 s instead of 56 s)."""
    scenario = (get_scenario("random-targets"),)
    pid, mpc, agent = (EvalJob(name, scenario) for name in ("pid", "mpc-of", "ppo"))
    assert job_steps(pid) == job_steps(mpc) == job_steps(agent)
    assert job_cost(mpc) == MPC_STEP_COST * job_cost(pid)
    assert job_cost(agent) == job_cost(pid)
    assert baselines.step_cost("mpc-ipopt") > baselines.step_cost("mpc") > 1
