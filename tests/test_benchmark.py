"""The speed benchmark runs end to end and writes what it promises (it asserts no timings)."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from sb3_odirl.benchmark.speed import main


def test_speed_benchmark_writes_its_json(tmp_path):
    out = tmp_path / "speed.json"
    main(
        [
            "--pairs",
            "OdirlPointMazeHardExploration",
            "--rounds",
            "1",
            "--repeats",
            "2",
            "--schedules",
            "5",
            "--dd-rounds",
            "2",
            "--out",
            str(out),
        ]
    )
    result = json.loads(out.read_text())
    methods = [r["method"] for r in result["runs"]]
    assert methods == ["PPO", "AIRL", "ODIRL", "ODIRL-5"]
    for run in result["runs"]:
        assert run["target_steps"] == 2048 and run["us_per_target_step"] > 0
        assert abs(sum(run["share"].values()) - 1.0) < 1e-3  # the parts add up to the wall time
        assert "simulation" in run["share"] and "ppo_update" in run["share"]
        times = run["us_per_target_step_repeats"]
        assert len(times) == 2 and run["us_per_target_step"] == min(times)  # the lower middle of two
    odirl = result["runs"][2]
    assert "classifiers" in odirl["share"] and odirl["source_steps"] == 2048 // 30
    assert result["runs"][1]["ratio_to_AIRL"] == 1.0
    assert result["runs"][1]["ratio_to_AIRL_by_repeat"] == [1.0, 1.0]
    assert len(odirl["ratio_to_AIRL_by_repeat"]) == 2 and odirl["ratio_to_AIRL_paired_median"] > 0
    low, high = odirl["ratio_to_AIRL_paired_median_ci90"]
    assert min(odirl["ratio_to_AIRL_by_repeat"]) <= low <= odirl["ratio_to_AIRL_paired_median"] <= high
    assert high <= max(odirl["ratio_to_AIRL_by_repeat"])
    # odirl.yml's schedule and classifiers, the one asked for, then DARC's training noise.
    assert [q["updates_per_round"] for q in result["dd_quality"]] == [20, 5, 20]
    assert [q["input_noise"] for q in result["dd_quality"]] == [0.0, 0.0, 1.0]
    assert {q["batch_size"] for q in result["dd_quality"]} == {64}
    assert len(result["dd_quality"][0]["corr_by_round"]) == 2
    assert result["provenance"]["commit"]


def test_step_reward_mode_times_both_reward_paths_with_the_overrides(tmp_path):
    out = tmp_path / "speed.json"
    main(
        [
            *("--pairs", "OdirlPointMazeHardExploration", "--rounds", "1", "--repeats", "1", "--dd-rounds", "0"),
            *("--step-reward", "--set", "n_envs=1", "n_steps=128", "--out", str(out)),
        ]
    )
    result = json.loads(out.read_text())
    runs = {r["method"]: r for r in result["runs"]}
    assert list(runs) == ["PPO", "AIRL", "AIRL (predict_processed)"]
    assert {r["target_steps"] for r in runs.values()} == {128}  # one env x 128 steps, as overridden
    for method in ("AIRL", "AIRL (predict_processed)"):
        assert runs[method]["share"]["learned_reward"] > 0
    assert result["overrides"] == ["n_envs=1", "n_steps=128"] and result["dd_quality"] == []


def test_median_interval_brackets_the_median_and_narrows_with_more_data():
    from sb3_odirl.benchmark.speed import median_interval

    rng = np.random.default_rng(0)
    few, many = rng.normal(1.15, 0.05, 7), rng.normal(1.15, 0.05, 70)
    (lo_few, hi_few), (lo_many, hi_many) = median_interval(list(few)), median_interval(list(many))
    assert lo_few <= np.median(few) <= hi_few and lo_many <= np.median(many) <= hi_many
    assert hi_many - lo_many < hi_few - lo_few
    assert median_interval([1.2] * 5) == [1.2, 1.2]


def test_dd_expert_report_of_a_saved_model(tmp_path):
    from sb3_odirl import ODIRL
    from sb3_odirl.benchmark.dd_expert import main as dd_expert_main

    model = ODIRL(
        "MlpPolicy",
        "OdirlPointMazeHardExploration-target-v0",
        seed=0,
        n_steps=256,
        policy_kwargs=dict(net_arch=[8]),
        classifier_updates_per_round=2,
    )
    model.learn(512)
    model.save(tmp_path / "odirl.zip")
    out = tmp_path / "dd.json"
    dd_expert_main([str(tmp_path / "odirl.zip"), "--out", str(out)])
    (row,) = json.loads(out.read_text())["models"]
    assert row["transitions"] == 50 * 300 and row["classifier_updates"] == model.dynamics.n_updates == 4
    assert 0.01 < row["infeasible_share"] < 0.2  # the expert's way through the gap
    # The AUC of the saved model's own DD (the in-memory model's: save keeps the classifiers), by scikit-learn.
    from sklearn.metrics import roc_auc_score

    import odirl_envs
    from sb3_odirl.benchmark.diagnostics import expert_transitions

    obs, acts, next_obs = expert_transitions(model.demonstrations)
    replayed = odirl_envs.replay_transitions(model.pair.target_id, obs, acts)
    infeasible = np.abs(replayed - next_obs).max(axis=1) > 1e-6
    dd = model.dynamics.dd(obs, acts, next_obs)
    assert row["dd_infeasible_auc"] == pytest.approx(roc_auc_score(infeasible, -dd))
    assert row["dd_infeasible_mean"] == pytest.approx(dd[infeasible].mean(), rel=1e-5)


def test_maze_benchmark_writes_runs_and_resumes(tmp_path):
    from sb3_odirl.benchmark.maze import main as maze_main

    out, models = tmp_path / "maze", tmp_path / "models"
    argv = ["--seeds", "0", "--methods", "ODIRL (expert_neg)", "-n", "2048", "--evals", "1", "--episodes", "1"]
    argv += [
        "--env",
        "OdirlPointMazeHardExploration-target-v0",
        "--out",
        str(out),
        "--models",
        str(models),
        "--exact-dd",
        "--set",
        "n_steps=128",
        "ent_coef=0.01",
    ]
    maze_main(argv)
    run = json.loads((out / "ODIRL_(expert_neg)_seed0.json").read_text())
    assert run["exact_dd"] and run["overrides"] == {"n_steps": 128, "ent_coef": 0.01}
    assert run["final"]["target_steps"] == 2048 and run["source_steps"] == 2048 // 30
    assert run["dd"]["dd_infeasible_auc"] == 1.0  # the exact DD ranks the forbidden transitions perfectly
    assert (models / "ODIRL_expert_neg_seed0.zip").is_file()
    first = (out / "ODIRL_(expert_neg)_seed0.json").stat().st_mtime_ns
    maze_main(argv)  # resumable: a finished run is not trained again
    assert (out / "ODIRL_(expert_neg)_seed0.json").stat().st_mtime_ns == first
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["runs"]) == 1 and summary["provenance"]["commit"]
    assert summary["provenance"]["commit_at_start"] == summary["provenance"]["commit"]  # nothing committed meanwhile
    assert summary["partial"] is False and run["provenance"]["command"]  # each run carries its own provenance
    # A summary of what is there, without training: seed 1 was asked for and is missing.
    maze_main([*argv[:1], "0,1", *argv[2:], "--summary-only"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["partial"] is True and summary["missing"] == ["ODIRL (expert_neg) seed 1"]
    assert not (out / "ODIRL_(expert_neg)_seed1.json").exists()


def test_compare_runs_any_pair_and_refuses_the_maze_only_diagnostic(tmp_path):
    import pytest

    from sb3_odirl.benchmark.compare import main as compare_main

    out = tmp_path / "cheetah"
    argv = ["--env", "OdirlHalfCheetah-target-v0", "--seeds", "0", "-n", "512", "--evals", "1", "--episodes", "1"]
    argv += ["--out", str(out), "--models", str(tmp_path / "m")]
    tiny = ["--set", "n_steps=64", "n_envs=4", "demo_batch_size=128", "batch_size=64", "n_epochs=1"]
    compare_main([*argv, "--methods", "GAIL", *tiny])
    # The locomotion entries train the classifiers once per 50,000 target steps (the paper's code); here per 256.
    compare_main([*argv, "--methods", "ODIRL (paper)", *tiny, "classifier_update_interval=256"])
    runs = {r["label"]: r for r in map(json.loads, map(pathlib.Path.read_text, out.glob("*_seed0.json")))}
    assert set(runs) == {"GAIL", "ODIRL (paper)"}
    for r in runs.values():
        assert r["env_id"] == "OdirlHalfCheetah-target-v0" and r["final"]["target_steps"] == 512
        assert "reached_rate" not in r["final"]  # no goal
    assert runs["GAIL"]["dd"] == {}
    dd = runs["ODIRL (paper)"]["dd"]  # DD against the target's replays: nearly every expert transition misses
    assert dd["infeasible_share"] > 0.9 and -1 <= dd["dd_miss_spearman"] <= 1 and "dd_infeasible_auc" not in dd
    assert runs["ODIRL (paper)"]["source_steps"] == 512 // 100  # the locomotion ratio, from odirl.yml
    with pytest.raises(ValueError, match="OdirlPointMazeHardExploration-target-v0 only"):
        compare_main([*argv, "--exact-dd", "--out", str(tmp_path / "other")])


def test_results_table_counts_the_seeds_that_reach_the_goal(tmp_path):
    from sb3_odirl.benchmark.table import load_runs, rows

    def run(seed, reached):
        final = {"reached_rate": reached, "success_rate": reached, "return_mean": -10.0 * seed}
        return {"label": "AIRL", "env_id": "E", "seed": seed, "history": [final], "final": final}

    for seed, reached in ((2, 0.95), (0, 1.0), (1, 0.5)):
        (tmp_path / f"AIRL_seed{seed}.json").write_text(json.dumps(run(seed, reached)))
    (tmp_path / "summary.json").write_text("{}")  # not a run
    table = rows(load_runs([str(tmp_path)]))
    assert len(table) == 3
    assert "| 0,1,2 | 2 of 3 |" in table[2] and "1: 0.50 / 0.50 / -10.0" in table[2]
    from sb3_odirl.benchmark.table import compact_rows, dd_rows

    dd = {"dd_infeasible_auc": 0.25, "dd_infeasible_mean": -1.0, "dd_feasible_mean": 0.5, "expert_support": None}
    with_dd = [{**run(0, 1.0), "label": "ODIRL (paper)", "dd": dd}, {**run(1, 1.0), "dd": {}}]
    assert dd_rows(with_dd)[2:] == ["| ODIRL (paper) | E | 0: 0.25 / -1.00 / +0.50 / - |"]  # runs without DD left out

    maze_runs = [{**r, "env_id": "OdirlPointMaze-target-v1"} for r in load_runs([str(tmp_path)])]
    maze_runs[0]["source_steps"] = 5
    assert (
        compact_rows(maze_runs)[2] == "| AIRL | OdirlPointMaze-target-v1 | 3 | 2 of 3 | -10.0 (-20.0 to -0.0) | 0 |"
    )  # -10 * 0 is -0.0; source steps: the median over seeds


def test_locomotion_table_scores_each_seed_against_random_expert_and_oracle():
    import odirl_envs
    from sb3_odirl.benchmark.table import compact_rows

    stats = odirl_envs.load_stats("OdirlAnt")
    random_source, expert_source = stats["random"]["source"]["return_mean"], stats["source"]["return_mean"]
    expert_target = stats["target"]["return_mean"]

    def run(label, env, seed, ret, **extra):
        final = {"return_mean": ret, "target_steps": 1000}
        return {"label": label, "env_id": env, "seed": seed, "history": [final], "final": final, **extra}

    halfway = random_source + 0.5 * (expert_source - random_source)
    source = [run("AIRL", "OdirlAnt-source-v0", s, r) for s, r in ((0, halfway), (1, expert_source))]
    assert compact_rows(source)[2].endswith("| 0.75 (0.50 / 1.00) |  | 1,000 |")  # every step is a source step
    target = [run("PPO (ground truth)", "OdirlAnt-target-v0", 0, expert_target + 100.0)]
    target += [run("ODIRL (paper)", "OdirlAnt-target-v0", s, expert_target + 50.0, source_steps=10) for s in (0, 1)]
    row = compact_rows(target)[3]
    assert row.startswith("| ODIRL (paper) | OdirlAnt-target-v0 | 2 |") and "| 0.50 (0.50 / 0.50) | 10 |" in row
    import pytest

    with pytest.raises(ValueError, match="one table each"):
        compact_rows([*target, {**target[0], "final": {"return_mean": 0.0, "reached_rate": 1.0}}])


def test_game_diagnostics_record_both_terms_of_the_logit(tmp_path):
    import pytest

    from sb3_odirl.benchmark.game import MAZE_LANDMARKS
    from sb3_odirl.benchmark.game import main as game_main

    out = tmp_path / "game.json"
    tiny = ["n_steps=64", "n_envs=2", "batch_size=64", "n_epochs=1", "demo_batch_size=64", "bc_pretrain_samples=0"]
    game_main(["--seed", "100", "--rounds", "2", "--every", "1", "--out", str(out), "--set", *tiny])
    result = json.loads(out.read_text())
    assert [h["round"] for h in result["history"]] == [1, 2] and result["history"][1]["target_steps"] == 256
    h = result["history"][-1]
    for name in ("expert", "gen"):
        assert 0.0 <= h[f"disc_acc_{name}"] <= 1.0 and h[f"neg_log_pi_{name}"] > -10
    assert set(h["g"]) == set(MAZE_LANDMARKS) and 0.85 < result["demo_states_within_success_radius"] < 1.0
    with pytest.raises(SystemExit):  # diagnostics are for tuning seeds only
        game_main(["--seed", "3", "--out", str(out)])


def test_normalized_scores_put_random_at_0_the_expert_at_1_and_the_oracle_at_1_in_a_target():
    import odirl_envs
    from sb3_odirl.benchmark.table import normalized_score, rows, target_score

    stats = odirl_envs.load_stats("OdirlHalfCheetah")
    source, target = odirl_envs.PAIRS["OdirlHalfCheetah"].ids
    assert normalized_score(stats["random"]["source"]["return_mean"], source) == pytest.approx(0.0)
    assert normalized_score(stats["source"]["return_mean"], source) == pytest.approx(1.0)
    assert normalized_score(stats["target"]["return_mean"], target) == pytest.approx(1.0)  # the expert in the target
    assert target_score(stats["target"]["return_mean"], target, [3000.0, 1000.0, 2000.0]) == pytest.approx(0.0)
    assert target_score(2000.0, target, [3000.0, 1000.0, 2000.0]) == pytest.approx(1.0)  # the oracle's median

    def run(label, seed, ret):
        final = {"return_mean": ret}
        return {"label": label, "env_id": target, "seed": seed, "history": [final], "final": final}

    table = rows([run("PPO (ground truth)", 0, 2000.0), run("AIRL", 0, stats["target"]["return_mean"])])
    assert "0: 2000.0 (" in table[2] and "/ 1.00)" in table[2] and "/ 0.00)" in table[3]


def test_as_trained_scores_the_evaluations_in_the_env_as_trained():
    from sb3_odirl.benchmark.table import as_trained

    def point(ret, trained=None):
        return {"return_mean": ret, **({} if trained is None else {"as_trained": {"return_mean": trained}})}

    fixed = {"label": "AIRL", "env_id": "OdirlAnt-target-v0", "seed": 0}
    fixed["history"] = [point(300.0, 900.0), point(100.0, 1200.0)]
    fixed["final"] = fixed["history"][-1]
    older = {**fixed, "seed": 1, "history": [point(50.0), point(60.0)], "final": point(60.0)}
    (run,) = as_trained([fixed, older])  # the run made before the diagnostic is left out
    assert [h["return_mean"] for h in run["history"]] == [900.0, 1200.0] and run["final"]["return_mean"] == 1200.0
    assert fixed["final"]["return_mean"] == 100.0  # the registered env's scores are not overwritten


def test_overview_table_has_one_row_per_method_and_one_column_per_pair():
    import odirl_envs
    from sb3_odirl.benchmark.table import overview_rows

    ant = odirl_envs.load_stats("OdirlAnt")
    expert_target = ant["target"]["return_mean"]

    def run(label, env, seed, ret, **final):
        final = {"return_mean": ret, **final}
        return {"label": label, "env_id": env, "seed": seed, "history": [final], "final": final}

    runs = [run("PPO (ground truth)", "OdirlAnt-target-v0", 0, expert_target + 100.0)]
    runs += [run("AIRL", "OdirlAnt-target-v0", s, expert_target + 50.0 * s) for s in (1, 0)]
    runs += [run("AIRL", "OdirlPointMaze-target-v1", s, -10.0, reached_rate=r) for s, r in ((0, 1.0), (1, 0.5))]
    runs += [run("AIRL", "OdirlAnt-source-v0", 0, ant["source"]["return_mean"])]
    table = overview_rows(runs)
    assert table[0].startswith("| method | OdirlPointMaze: seeds at the goal") and "OdirlAnt: score" in table[0]
    assert "OdirlHalfCheetah" not in table[0]  # a pair without runs has no column
    assert table[2] == "| AIRL | 1 of 2; -10.0 | 0.25 (0.00 / 0.50); 1,037 |"  # seeds in order; oracle = 1
    assert table[3].startswith("| PPO (ground truth) |  | 1.00 (1.00)")  # not run on the maze: empty cell
    assert table[4] == "| AIRL, in the source |  | 1.00 (1.00); 2,914 |"  # normalized: the expert is 1
    assert (
        table[5].startswith("| the source expert, executed in the target | never reaches; ")
        and "0.00; 1,012" in table[5]
    )


def test_dd_compact_table_summarizes_auc_on_mazes_and_spearman_on_locomotion():
    from sb3_odirl.benchmark.table import dd_compact_rows

    def run(env, seed, dd, reached=None):
        final = {"return_mean": 0.0} if reached is None else {"return_mean": 0.0, "reached_rate": reached}
        return {"label": "ODIRL (paper)", "env_id": env, "seed": seed, "history": [final], "final": final, "dd": dd}

    def maze_dd(auc, forbidden):
        return {
            "dd_expert_mean": -1.0,
            "dd_infeasible_auc": auc,
            "dd_infeasible_mean": forbidden,
            "dd_feasible_mean": 0.0,
        }

    runs = [
        run("M", s, maze_dd(a, f), r) for s, a, f, r in ((1, 0.2, -3.0, 0.0), (0, 1.0, -1.0, 1.0), (2, 0.4, -2.0, 0.5))
    ]
    runs += [run("L", s, {"dd_expert_mean": m, "dd_miss_spearman": c}) for s, m, c in ((0, 0.5, -0.2), (1, 0.1, 0.4))]
    runs.append({**run("L", 2, {}), "label": "AIRL"})  # no DD: left out
    table = dd_compact_rows(runs)
    assert len(table) == 4
    assert table[2] == "| ODIRL (paper) | M | 3 | 0.40 (0.20 to 1.00) | -2.00 / +0.00 | 1 of 3 |"
    assert table[3] == "| ODIRL (paper) | L | 2 | 0.10 (-0.20 / 0.40) | +0.30 |  |"  # per seed, in seed order


def test_per_seed_table_has_one_row_per_run_with_its_curve_and_scores():
    import odirl_envs
    from sb3_odirl.benchmark.table import seed_rows

    expert_target = odirl_envs.load_stats("OdirlAnt")["target"]["return_mean"]

    def run(label, seed, returns, terminated=None):
        history = [
            {"return_mean": r, "terminated_rate": t}
            for r, t in zip(returns, terminated or [0.0] * len(returns), strict=True)
        ]
        return {"label": label, "env_id": "OdirlAnt-target-v0", "seed": seed, "history": history, "final": history[-1]}

    runs = [
        run("PPO (ground truth)", 0, [1000.0, expert_target + 200.0]),
        run("AIRL", 1, [900.0, expert_target + 100.0], [0.4, 0.0]),
        run("AIRL", 0, [1234.4, expert_target]),
    ]
    table = seed_rows(runs)
    assert table[0].endswith("| final (normalized score / target score) |")  # a target with its oracle
    assert [row.split(" | ")[:2] for row in table[2:]] == [
        ["| AIRL", "0"],
        ["| AIRL", "1"],
        ["| PPO (ground truth)", "0"],
    ]
    assert "| 1,234 / " in table[2] and table[2].endswith(" / 0.00) |")  # the expert in the target scores 0
    assert "900 (0.4) / " in table[3] and table[3].endswith(" / 0.50) |")  # terminated share; half way to the oracle
    with pytest.raises(ValueError, match="one env"):
        seed_rows([*runs, {**runs[0], "env_id": "OdirlAnt-source-v0"}])
