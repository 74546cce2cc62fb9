"""agents.train_ppo and agents.evaluate end to end: a tiny PPO run through the command
line, its artifacts, --resume, and the evaluation's statistics and reproducibility."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

import agents.evaluate as evaluate_module
from agents.config import TrainConfig, load_config, parse_config
from agents.evaluate import run_episodes, wilson_interval
from agents.policies import load_policy
from tests.agents.conftest import (
    ENV_ID,
    N_ENVS,
    TINY,
    TOTAL,
    assert_exit_2_with_one_line,
    run_module,
)

RESUMED_TOTAL = 4096
STEPS = re.compile(r"checkpoint_(\d+)_steps$")


def checkpoint_steps(run_dir: Path) -> set[int]:
    found = (STEPS.search(p.name) for p in (run_dir / "checkpoints").iterdir())
    return {int(m.group(1)) for m in found if m}


def events_files(run_dir: Path) -> set[Path]:
    return set((run_dir / "tb").rglob("events.out.tfevents.*"))


# --- the smoke run ------------------------------------------------------------------


def test_smoke_run_writes_every_artifact(smoke_run: Path) -> None:
    for name in ("final_model.zip", "vecnormalize.pkl", "config.yaml", "metrics.json"):
        assert (smoke_run / name).is_file(), name
    leftovers = [p for p in smoke_run.rglob("*") if ".partial" in p.name]
    assert leftovers == []


def test_smoke_run_config_is_the_resolved_one(smoke_run: Path) -> None:
    expected = parse_config({ENV_ID: {**TINY, "n_timesteps": TOTAL, "n_envs": N_ENVS}})
    assert load_config(smoke_run / "config.yaml") == expected


def test_smoke_run_metrics(smoke_run: Path) -> None:
    metrics = json.loads((smoke_run / "metrics.json").read_text())
    assert metrics["timesteps"] == TOTAL
    assert metrics["seed"] == 0
    final = metrics["final_evaluation"]
    assert final["episodes"] == TINY["eval_episodes"]
    assert final["seed"] == 10_000
    assert 0.0 <= final["success_rate"] <= 1.0
    low, high = final["success_rate_ci95"]
    assert 0.0 <= low <= final["success_rate"] <= high <= 1.0
    for key in ("mean_return", "std_return", "mean_landing_error_m", "mean_episode_length"):
        assert math.isfinite(final[key]), key
    assert 1 <= final["mean_episode_length"] <= TINY["max_episode_steps"]
    # The final evaluation runs on the training env (its max_episode_steps, not 500).
    assert final["max_episode_steps"] == TINY["max_episode_steps"]
    assert final["env_kwargs"] == {}
    assert final["observation_normalization"] == str(smoke_run / "vecnormalize.pkl")
    assert metrics["eval_timesteps"] == [1024, 2048]
    assert len(metrics["eval_success_rates"]) == 2
    assert all(0.0 <= rate <= 1.0 for rate in metrics["eval_success_rates"])


def test_smoke_run_checkpoints(smoke_run: Path) -> None:
    names = {p.name for p in (smoke_run / "checkpoints").iterdir()}
    assert names == {"checkpoint_1024_steps", "checkpoint_2048_steps"}
    for name in names:
        contents = {p.name for p in (smoke_run / "checkpoints" / name).iterdir()}
        assert contents == {"model.zip", "vecnormalize.pkl", "manifest.json"}


def test_smoke_run_eval_log(smoke_run: Path) -> None:
    with np.load(smoke_run / "eval" / "evaluations.npz") as log:
        np.testing.assert_array_equal(log["timesteps"], [1024, 2048])
        assert log["results"].shape == (2, TINY["eval_episodes"])
        assert log["ep_lengths"].max() <= TINY["max_episode_steps"]
        assert log["successes"].shape == (2, TINY["eval_episodes"])


def test_smoke_run_tensorboard(smoke_run: Path) -> None:
    events = events_files(smoke_run)
    assert events
    assert all(p.stat().st_size > 0 for p in events)


def test_smoke_run_gif(smoke_run: Path) -> None:
    with Image.open(smoke_run / "episodes.gif") as gif:
        assert gif.format == "GIF"
        assert gif.n_frames > 1
        assert gif.width > 0
        assert gif.height > 0


def test_evaluate_cli_on_the_run_is_reproducible(smoke_run: Path, tmp_path: Path) -> None:
    reports = []
    for name in ("first.json", "second.json"):
        out = tmp_path / name
        result = run_module(
            "agents.evaluate", "--policy", smoke_run, "--episodes", 8, "--seed", 3, "--json", out
        )
        assert result.returncode == 0, result.stderr[-3000:]
        assert "success rate" in result.stdout
        reports.append(out.read_text())
    assert reports[0] == reports[1]
    report = json.loads(reports[0])
    assert report["policy"] == str(smoke_run)
    assert report["seed"] == 3
    assert report["episodes"] == 8
    assert 0.0 <= report["success_rate"] <= 1.0
    assert report["success_rate"] * 8 == pytest.approx(round(report["success_rate"] * 8))
    low, high = report["success_rate_ci95"]
    assert 0.0 <= low <= report["success_rate"] <= high <= 1.0
    assert 1 <= report["mean_episode_length"] <= 500


# --- resuming -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def resumed_run(smoke_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the smoke run, resumed in its new place up to 4096 steps."""
    run_dir = tmp_path_factory.mktemp("resumed") / "run"
    shutil.copytree(smoke_run, run_dir)
    result = run_module("agents.train_ppo", "--resume", run_dir, "--total-timesteps", RESUMED_TOTAL)
    assert result.returncode == 0, result.stderr[-3000:]
    latest = run_dir / "checkpoints" / "checkpoint_2048_steps"
    assert f"resuming from {latest} at 2048 steps" in result.stdout
    return run_dir


def test_resume_continues_the_step_count(resumed_run: Path) -> None:
    metrics = json.loads((resumed_run / "metrics.json").read_text())
    assert metrics["timesteps"] == RESUMED_TOTAL
    steps = checkpoint_steps(resumed_run)
    assert max(steps) == RESUMED_TOTAL
    assert {1024, 2048} <= steps
    assert max(metrics["eval_timesteps"]) == RESUMED_TOTAL
    assert min(metrics["eval_timesteps"]) > TOTAL  # a new session evaluates anew
    assert load_config(resumed_run / "config.yaml").n_timesteps == RESUMED_TOTAL
    for step in steps:
        checkpoint = resumed_run / "checkpoints" / f"checkpoint_{step}_steps"
        assert (checkpoint / "vecnormalize.pkl").is_file()
    assert [p for p in resumed_run.rglob("*") if ".partial" in p.name] == []


def test_resume_keeps_the_checkpoint_schedule(resumed_run: Path) -> None:
    assert checkpoint_steps(resumed_run) == {1024, 2048, 3072, 4096}


def test_resume_logs_tensorboard_into_the_resumed_run(smoke_run: Path, resumed_run: Path) -> None:
    copied = {resumed_run / p.relative_to(smoke_run) for p in events_files(smoke_run)}
    assert events_files(resumed_run) - copied
    assert len(events_files(smoke_run)) == 1


def test_resume_without_checkpoints_exits_2(smoke_run: Path, tmp_path: Path) -> None:
    run_dir = tmp_path / "no_checkpoints"
    run_dir.mkdir()
    shutil.copy(smoke_run / "config.yaml", run_dir / "config.yaml")
    result = run_module("agents.train_ppo", "--resume", run_dir)
    assert_exit_2_with_one_line(result, "--resume", "no complete checkpoint")
    assert not (run_dir / "final_model.zip").exists()


def test_a_new_run_refuses_a_run_directory_holding_one(smoke_run: Path, tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    shutil.copytree(smoke_run, run_dir)
    before = {p: p.stat().st_mtime_ns for p in run_dir.rglob("*")}
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump({ENV_ID: TINY}))
    result = run_module(
        "agents.train_ppo", "--config", config, "--run-dir", run_dir, "--total-timesteps", TOTAL
    )
    assert_exit_2_with_one_line(result, f"{run_dir} already holds a run", f"--resume {run_dir}")
    assert {p: p.stat().st_mtime_ns for p in run_dir.rglob("*")} == before


def test_resume_without_a_run_exits_2(tmp_path: Path) -> None:
    result = run_module("agents.train_ppo", "--resume", tmp_path / "empty")
    assert_exit_2_with_one_line(result, "--resume", "config.yaml")


# --- evaluate ------------------------------------------------------------------------


Z = 1.959963984540054


def wilson_reference(k: int, n: int) -> tuple[float, float]:
    """The Wilson score interval from its textbook form (roots of a quadratic in p)."""
    # n (p - k/n)^2 = z^2 p (1 - p)  <=>  (n + z^2) p^2 - (2k + z^2) p + k^2 / n = 0
    a, b, c = n + Z**2, -(2 * k + Z**2), k * k / n
    root = math.sqrt(b * b - 4 * a * c)
    return ((-b - root) / (2 * a), (-b + root) / (2 * a))


@pytest.mark.parametrize(
    ("k", "n", "expected"),
    [
        (0, 10, (0.0, 0.277532)),
        (10, 10, (0.722468, 1.0)),
        (5, 10, (0.236593, 0.763407)),
        (1, 10, (0.017876, 0.404150)),
        (50, 100, (0.403832, 0.596168)),
    ],
)
def test_wilson_interval_known_values(k: int, n: int, expected: tuple[float, float]) -> None:
    assert wilson_interval(k, n) == pytest.approx(expected, abs=1e-6)


def test_wilson_interval_of_no_trials_is_everything() -> None:
    assert wilson_interval(0, 0) == (0.0, 1.0)


@pytest.mark.parametrize("n", [1, 2, 3, 7, 10, 32, 100, 1000])
def test_wilson_interval_matches_the_formula(n: int) -> None:
    for k in range(n + 1):
        low, high = wilson_interval(k, n)
        assert (low, high) == pytest.approx(wilson_reference(k, n), abs=1e-12)
        assert 0.0 <= low < high <= 1.0
        mirrored = wilson_interval(n - k, n)
        assert (low, high) == pytest.approx((1 - mirrored[1], 1 - mirrored[0]), abs=1e-12)
        if 0 < k < n:
            assert low < k / n < high


def test_wilson_interval_always_contains_the_rate() -> None:
    for n in [*range(1, 101), 1000]:
        for k in range(n + 1):
            low, high = wilson_interval(k, n)
            assert low <= k / n <= high, (k, n, low, high)


def test_wilson_interval_narrows_with_more_trials() -> None:
    widths = [high - low for low, high in (wilson_interval(n // 2, n) for n in (10, 100, 1000))]
    assert widths[0] > widths[1] > widths[2]


def assert_same_outcomes(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_run_episodes_is_independent_of_the_batch_size(monkeypatch: pytest.MonkeyPatch) -> None:
    policy = load_policy("heuristic")
    whole = run_episodes(policy, 6, seed=11)
    assert len(whole["return"]) == 6
    assert whole["length"].min() >= 1
    assert whole["success"].dtype == bool
    monkeypatch.setattr(evaluate_module, "MAX_WORLDS", 4)
    assert_same_outcomes(whole, run_episodes(policy, 6, seed=11))
    # Episode k is world seed + k's first episode: a prefix is the same episodes.
    assert_same_outcomes({k: v[:2] for k, v in whole.items()}, run_episodes(policy, 2, seed=11))


def test_run_episodes_of_a_trained_policy_is_independent_of_the_batch_size(
    smoke_run: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    policy = load_policy(str(smoke_run))
    whole = run_episodes(policy, 4, seed=3, max_episode_steps=50)
    monkeypatch.setattr(evaluate_module, "MAX_WORLDS", 1)
    assert_same_outcomes(whole, run_episodes(policy, 4, seed=3, max_episode_steps=50))


@pytest.fixture(scope="module")
def points_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run directory holding an untrained model of the action_mode='points' env."""
    from stable_baselines3 import PPO

    from agents.sb3_vec_env import SquishyDropSB3VecEnv

    run_dir = tmp_path_factory.mktemp("points")
    venv = SquishyDropSB3VecEnv(1, action_mode="points")
    PPO("MlpPolicy", venv, device="cpu").save(str(run_dir / "final_model.zip"))
    venv.close()
    config = TrainConfig(normalize=False, max_episode_steps=5, env_kwargs={"action_mode": "points"})
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config.to_yaml_entry()))
    return run_dir


def test_policy_trained_on_another_action_space_is_refused(points_run: Path) -> None:
    with pytest.raises(ValueError, match="action space") as caught:
        evaluate_module.evaluate(str(points_run), 2, seed=0, env_kwargs={})
    assert str(points_run) in str(caught.value)
    assert "env_kwargs" in str(caught.value)


def test_a_run_is_evaluated_with_its_own_env_kwargs_by_default(points_run: Path) -> None:
    report = evaluate_module.evaluate(str(points_run), 2, seed=0)
    assert report["env_kwargs"] == {"action_mode": "points"}
    assert report["max_episode_steps"] == 5
    assert 1 <= report["mean_episode_length"] <= 5
    assert report["observation_normalization"] is None


def test_policy_is_accepted_with_its_own_env_kwargs(points_run: Path) -> None:
    policy = load_policy(str(points_run), {"action_mode": "points"})
    outcomes = run_episodes(policy, 2, seed=0, env_kwargs={"action_mode": "points"},
                            max_episode_steps=5)  # fmt: skip
    assert outcomes["length"].shape == (2,)
    assert 1 <= outcomes["length"].min() <= outcomes["length"].max() <= 5


def test_evaluate_cli_refuses_a_missing_run(tmp_path: Path) -> None:
    out = tmp_path / "out.json"
    result = run_module(
        "agents.evaluate", "--policy", tmp_path / "nonexistent_dir", "--episodes", 2,
        "--json", out,
    )  # fmt: skip
    assert_exit_2_with_one_line(result, "nonexistent_dir", "final_model.zip")
    assert not out.exists()
