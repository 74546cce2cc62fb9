"""agents.train_rllib: PPO on Ray RLlib's new API stack over the native vector env, on a
local Ray instance with 2 env runners (skipped where Ray RLlib is not installed: it is
the optional extra `rllib`), and its argument checks (run everywhere)."""

from __future__ import annotations

import importlib.util
import json
import math
import re
import sys
from pathlib import Path

import pytest

from agents.train_rllib import main
from tests.agents.conftest import assert_one_error_line, run_main, run_module

HAS_RLLIB = importlib.util.find_spec("ray") is not None and (
    importlib.util.find_spec("ray.rllib") is not None
)


@pytest.mark.skipif(not HAS_RLLIB, reason="Ray RLlib is not installed (extra: rllib)")
def test_two_env_runners_train_on_the_native_vector_env(tmp_path: Path):
    run_dir = tmp_path / "run"
    result = run_module(
        "agents.train_rllib",
        "--env-runners", 2, "--envs-per-env-runner", 4, "--total-timesteps", 2048,
        "--max-episode-steps", 100, "--run-dir", run_dir,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = json.loads((run_dir / "metrics.json").read_text())
    # One rollout: 256 steps of each runner's 4 worlds.
    assert metrics["timesteps"] == 2048 and metrics["iterations"] == 1
    for entry in metrics["sampled_by"]:  # one CPU each: one simulator thread each
        assert re.fullmatch(r"SquishyDropVectorEnv on \S+, 1 simulator thread", entry), entry
    assert len(metrics["sampled_by"]) == 2
    # 256 steps of a 100-step limit: every world has ended episodes.
    assert math.isfinite(metrics["episode_return_mean"])
    assert 0.0 <= metrics["success_rate_last_100_episodes"] <= 1.0
    assert any((run_dir / "checkpoint").iterdir())
    assert f"run saved in {run_dir / 'checkpoint'}" in result.stdout


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (["--env-kwargs", '{"num_pegs": 99}'], ["--env-kwargs", "num_pegs"]),
        (["--env-kwargs", '{"max_episode_steps": 9}'], ["--max-episode-steps"]),
        (["--cpus-per-env-runner", "0"], ["--cpus-per-env-runner"]),
        (["--cpus-per-env-runner", "nan"], ["--cpus-per-env-runner"]),
        (["--env-runners", "-1"], ["--env-runners"]),
    ],
)
def test_bad_arguments_are_one_error_line(capsys, args, fragments):
    status, _, err = run_main(capsys, main, *args)
    assert status == 2
    assert_one_error_line(err, *fragments)


def test_without_ray_the_error_says_how_to_install_it(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray then raises ImportError
    monkeypatch.setitem(sys.modules, "ray.rllib", None)
    status, _, err = run_main(capsys, main, "--total-timesteps", "1")
    assert status == 2
    assert_one_error_line(err, "Ray RLlib is not installed", ".[rllib]")
