"""Learning-curve figures from benchmark runs: the statistics drawn are the runs' own."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_odirl.benchmark.figures import curves, draw_curves, main

ENV = "OdirlPointMaze-target-v1"


def run(label, seed, values, steps=(100, 200, 300)):
    history = [{"target_steps": s, "return_mean": v, "reached_rate": 0.0} for s, v in zip(steps, values, strict=True)]
    return {"label": label, "env_id": ENV, "seed": seed, "history": history, "final": history[-1]}


def test_curves_are_the_mean_and_the_range_over_seeds():
    runs = [run("AIRL", 0, [1.0, 2.0, 3.0]), run("AIRL", 1, [3.0, 2.0, 7.0]), run("GAIL", 0, [5.0, 5.0, 5.0])]
    c = curves(runs, "return_mean")
    np.testing.assert_array_equal(c["AIRL"]["steps"], [100, 200, 300])
    np.testing.assert_array_equal(c["AIRL"]["mean"], [2.0, 2.0, 5.0])
    np.testing.assert_array_equal(c["AIRL"]["low"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(c["AIRL"]["high"], [3.0, 2.0, 7.0])
    assert int(c["AIRL"]["n"]) == 2 and int(c["GAIL"]["n"]) == 1
    with pytest.raises(ValueError, match="different target steps"):
        curves([*runs, run("AIRL", 2, [1.0, 1.0], steps=(100, 200))], "return_mean")


def test_the_figure_is_written(tmp_path):
    runs = [run("AIRL", 0, [-110.0, -108.0, -107.0]), run("PPO (ground truth)", 0, [-107.0, -107.0, -106.0])]
    runs.append(run("BC", 0, [-120.0], steps=(0,)))  # no target steps: drawn as a level
    draw_curves(runs, "return_mean", tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="No runs to draw"):
        draw_curves([], "return_mean", tmp_path / "g.png")


def test_several_envs_give_one_panel_each_with_a_method_in_one_color(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    from sb3_odirl.benchmark import figures

    drawn = []
    monkeypatch.setattr(figures, "save_figure", lambda fig, path: drawn.append(fig))
    ant = "OdirlAnt-target-v0"
    runs = [run("AIRL", 0, [1.0, 2.0, 3.0]), run("GAIL", 0, [0.0, 1.0, 1.0])]
    runs += [{**run(label, 0, v), "env_id": ant} for label, v in (("GAIL", [5.0, 6.0, 9.0]), ("AIRL", [7, 8, 8]))]
    draw_curves(runs, "return_mean", tmp_path / "p.png")
    (fig,) = drawn
    maze, right = fig.axes[:2]
    assert [maze.get_title(), right.get_title()] == [f"{ENV} (1 seed)", f"{ant} (1 seed)"]
    color = {ax: {line.get_label().split(" (")[0]: line.get_color() for line in ax.get_lines()} for ax in (maze, right)}
    assert color[maze]["AIRL"] == color[right]["AIRL"] != color[maze]["GAIL"] == color[right]["GAIL"]
    (airl,) = [line for line in right.get_lines() if line.get_label().startswith("AIRL")]
    np.testing.assert_array_equal(airl.get_ydata(), [7, 8, 8])  # each panel draws its own env's runs
    assert right.get_legend() is not None and maze.get_legend() is None
    plt.close(fig)


def test_command_line_reads_the_run_files(tmp_path):
    import json

    for seed in (0, 1):
        (tmp_path / f"AIRL_seed{seed}.json").write_text(json.dumps(run("AIRL", seed, [1.0, 2.0, 3.0])))
    main([str(tmp_path), "--metric", "reached_rate", "--out", str(tmp_path / "c.png")])
    assert (tmp_path / "c.png").is_file()


@pytest.mark.parametrize("saved_in", ["runs", "benchmarks"])  # a new run's storage, or the repository's models
def test_alpha_ablation_reads_each_alphas_runs_and_replays_its_saved_models(tmp_path, saved_in):
    import json

    from sb3_odirl import ODIRL
    from sb3_odirl.benchmark.ablation import collect, draw, models_dir
    from sb3_odirl.benchmark.methods import run_model_path

    folder, models = tmp_path / "paper_maze_alpha", tmp_path / "runs" / "models"
    (models / "paper_maze_alpha").mkdir(parents=True)  # the storage folder exists, with or without the model
    tiny = dict(n_steps=64, batch_size=64, n_epochs=1, demo_batch_size=64, n_disc_updates_per_round=1)
    model = ODIRL("MlpPolicy", ENV, seed=0, alpha=10.0, policy_kwargs=dict(net_arch=[8]), **tiny)
    path = run_model_path(models_dir(tmp_path / saved_in / "models", folder), "ODIRL (paper, alpha 10)", 3)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    folder.mkdir()
    for seed, reached in ((3, 0.25), (4, 1.0)):  # seed 4 has results but no saved model
        r = run("ODIRL (paper, alpha 10)", seed, [0.0, 0.0, 0.0])
        r["final"] = {**r["final"], "reached_rate": reached}
        (folder / f"ODIRL_(paper,_alpha_10)_seed{seed}.json").write_text(json.dumps(r))
    data = collect([str(folder)], str(models), seeds=[3, 4], n_episodes=1)
    assert data[10.0]["reached"] == {3: 0.25, 4: 1.0} and data[0.0]["reached"] == {}
    paths = data[10.0]["paths"]
    assert list(paths) == [3]
    for domain in ("target", "source"):
        (xy,) = paths[3][domain]
        assert xy.shape == (301, 2)  # the start and the 300 steps of the fixed horizon
    draw(data, tmp_path / "alpha.png")
    assert (tmp_path / "alpha.png").stat().st_size > 10_000
