"""configs/rl_zoo/ppo.yml: RL Zoo's own file for SquishyDrop-v0. `rl_zoo3.train` takes it
as it is and `rl_zoo3.enjoy` replays the result (skipped where rl_zoo3, the extra `zoo`,
is missing); everywhere, its keys are ones the zoo passes on without a clash, and its
settings are those of configs/ppo_squishydrop.yaml."""

from __future__ import annotations

import importlib.util
import inspect
import re
from pathlib import Path

import pytest
import yaml
from stable_baselines3 import PPO

from agents.config import load_config
from tests.agents.conftest import ENV_ID, ROOT, run_module

ZOO_CONFIG = ROOT / "configs" / "rl_zoo" / "ppo.yml"
ZOO_KEYS = {"n_envs", "n_timesteps", "policy", "normalize", "policy_kwargs", "env_wrapper",
            "frame_stack", "callback", "vec_env_wrapper", "normalize_kwargs"}  # fmt: skip
"""Keys RL Zoo reads itself; it passes every other key to the algorithm's constructor."""
SET_BY_THE_ZOO = {"env", "device", "seed", "verbose", "tensorboard_log"}
"""PPO arguments the zoo passes itself: the same key in the file is a TypeError."""


def zoo_entry() -> dict:
    return yaml.safe_load(ZOO_CONFIG.read_text())[ENV_ID]


def test_every_key_is_the_zoo_s_or_a_ppo_argument_it_does_not_set_itself():
    ppo_arguments = set(inspect.signature(PPO.__init__).parameters) - {"self"}
    for key in zoo_entry():
        assert key in ZOO_KEYS or key in ppo_arguments - SET_BY_THE_ZOO, key


def test_same_settings_as_the_train_ppo_config():
    ours = load_config(ROOT / "configs" / "ppo_squishydrop.yaml")
    zoo = zoo_entry()
    assert zoo["policy"] == ours.policy and zoo["normalize"] == ours.normalize
    assert (zoo["n_envs"], zoo["n_timesteps"]) == (ours.n_envs, ours.n_timesteps)
    for key, value in zoo.items():
        if hasattr(ours.ppo, key):
            assert value == getattr(ours.ppo, key), key
    net = ours.policy_kwargs
    activation = {"tanh": "Tanh", "relu": "ReLU"}[net.activation_fn]
    expected = (
        f"dict(net_arch={net.net_arch}, activation_fn=nn.{activation}, "
        f"log_std_init={net.log_std_init})"
    )
    assert zoo["policy_kwargs"] == expected


@pytest.mark.skipif(
    importlib.util.find_spec("rl_zoo3") is None, reason="rl_zoo3 is not installed (extra: zoo)"
)
def test_rl_zoo_trains_with_the_file_and_enjoy_replays_it(tmp_path: Path):
    logs = tmp_path / "logs"
    zoo_args = ("--algo", "ppo", "--env", ENV_ID, "--gym-packages", "squishy_env")
    # -n: the shortest run, one rollout of 16 worlds x 256 steps.
    train = run_module("rl_zoo3.train", *zoo_args, "-conf", ZOO_CONFIG, "-n", 4096,
                       "--log-folder", logs, "--seed", 0, "--device", "cpu")  # fmt: skip
    assert train.returncode == 0, train.stderr[-3000:]
    run = logs / "ppo" / f"{ENV_ID}_1"
    assert (run / f"{ENV_ID}.zip").is_file()
    assert (run / ENV_ID / "vecnormalize.pkl").is_file()
    # Two whole episodes: 500 steps at most each.
    enjoy = run_module("rl_zoo3.enjoy", *zoo_args, "-f", logs, "-n", 1000, "--no-render",
                       "--deterministic", "--device", "cpu")  # fmt: skip
    assert enjoy.returncode == 0, enjoy.stderr[-3000:]
    assert "Loading running average" in enjoy.stdout  # the run's normalisation statistics
    episodes = re.search(r"^(\d+) Episodes$", enjoy.stdout, re.MULTILINE)
    assert episodes and int(episodes.group(1)) >= 2, enjoy.stdout[-3000:]
    assert re.search(r"^Success rate: \d+\.\d\d%$", enjoy.stdout, re.MULTILINE)
