"""The speed benchmark runs end to end and writes what it promises (it asserts no timings)."""

from __future__ import annotations

import json

from sb3_odirl.benchmark.speed import main


def test_speed_benchmark_writes_its_json(tmp_path):
    out = tmp_path / "speed.json"
    main(["--pairs", "OdirlPointMaze", "--rounds", "1", "--schedules", "5", "--dd-rounds", "2", "--out", str(out)])
    result = json.loads(out.read_text())
    methods = [r["method"] for r in result["runs"]]
    assert methods == ["PPO", "AIRL", "ODIRL", "ODIRL-5"]
    for run in result["runs"]:
        assert run["target_steps"] == 2048 and run["us_per_target_step"] > 0
        assert abs(sum(run["share"].values()) - 1.0) < 1e-3  # the parts add up to the wall time
        assert "simulation" in run["share"] and "ppo_update" in run["share"]
    odirl = result["runs"][2]
    assert "classifiers" in odirl["share"] and odirl["source_steps"] == 2048 // 30
    assert result["runs"][1]["ratio_to_AIRL"] == 1.0
    # odirl.yml's schedule and classifiers, the one asked for, then DARC's training noise.
    assert [q["updates_per_round"] for q in result["dd_quality"]] == [20, 5, 20]
    assert [q["input_noise"] for q in result["dd_quality"]] == [0.0, 0.0, 1.0]
    assert {q["batch_size"] for q in result["dd_quality"]} == {64}
    assert len(result["dd_quality"][0]["corr_by_round"]) == 2
    assert result["provenance"]["commit"]
