"""agents.config: the RL Zoo-style YAML entry, validated key by key into TrainConfig."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from agents import train_ppo
from agents.config import (
    PolicyKwargs,
    PPOArgs,
    TrainConfig,
    check_device,
    load_config,
    parse_config,
)
from tests.agents.conftest import assert_one_error_line, run_main

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "configs" / "ppo_squishydrop.yaml"
ENV_ID = "SquishyDrop-v0"


def entry(**keys: Any) -> dict[str, Any]:
    """A one-entry document {ENV_ID: keys}."""
    return {ENV_ID: keys}


def parse_error(document: Any) -> str:
    """The message of the ValueError parse_config raises for `document`."""
    with pytest.raises(ValueError) as caught:
        parse_config(document)
    return str(caught.value)


# --- valid documents ------------------------------------------------------------------


def test_empty_entry_gives_the_defaults() -> None:
    assert parse_config(entry()) == TrainConfig()


def test_keys_land_in_their_dataclasses() -> None:
    config = parse_config(
        entry(
            n_envs=4,
            n_steps=128,
            learning_rate=1e-3,
            target_kl=0.02,
            policy_kwargs={"net_arch": {"pi": [32], "vf": [64, 64]}, "activation_fn": "relu"},
            env_kwargs={"num_pegs": 2},
        )
    )
    assert config.n_envs == 4
    assert config.ppo == PPOArgs(n_steps=128, learning_rate=1e-3, target_kl=0.02)
    assert config.policy_kwargs == PolicyKwargs(
        net_arch={"pi": [32], "vf": [64, 64]}, activation_fn="relu"
    )
    assert config.env_kwargs == {"num_pegs": 2}


def test_ints_are_accepted_as_floats() -> None:
    config = parse_config(entry(learning_rate=1, gamma=1))
    assert config.ppo.learning_rate == 1.0
    assert isinstance(config.ppo.learning_rate, float)
    assert isinstance(config.ppo.gamma, float)


def test_target_kl_may_be_null() -> None:
    assert parse_config(entry(target_kl=None)).ppo.target_kl is None


def test_shipped_config_loads() -> None:
    config = load_config(SHIPPED)
    assert config.env_id == ENV_ID
    assert config.n_envs == 16
    assert config.n_timesteps == 500_000
    assert config.ppo.batch_size == 512
    assert config.ppo.learning_rate == pytest.approx(3e-4)
    assert config.policy_kwargs.log_std_init == -0.5
    assert config.policy_kwargs.net_arch == [64, 64]
    assert config.env_kwargs == {}


def test_shipped_config_round_trips() -> None:
    config = load_config(SHIPPED)
    assert parse_config(config.to_yaml_entry()) == config
    # ... and through YAML text, as train_ppo writes it into a run directory.
    text = yaml.safe_dump(config.to_yaml_entry(), sort_keys=False)
    assert parse_config(yaml.safe_load(text)) == config


def test_non_default_config_round_trips(tmp_path: Path) -> None:
    config = parse_config(
        entry(
            seed=7,
            vec_env="dummy",
            target_kl=0.015,
            use_sde=True,
            learning_rate=1e-5,
            policy_kwargs={"net_arch": {"pi": [16], "vf": [32]}, "ortho_init": False},
            env_kwargs={"action_mode": "points", "wind": 0.5},
        )
    )
    assert parse_config(config.to_yaml_entry()) == config
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(config.to_yaml_entry(), sort_keys=False))
    assert load_config(path) == config


# --- invalid documents ----------------------------------------------------------------


def test_unknown_top_level_key_is_named() -> None:
    message = parse_error(entry(n_envs=4, bogus_key=1))
    assert "bogus_key" in message
    assert "unknown key" in message


def test_unknown_policy_kwargs_key_is_named() -> None:
    message = parse_error(entry(policy_kwargs={"net_arch": [8], "bogus_layer": 3}))
    assert "policy_kwargs.bogus_layer" in message


@pytest.mark.parametrize(
    ("key", "value"),
    [("n_steps", "256"), ("learning_rate", "3e-4"), ("n_timesteps", "1e6")],
)
def test_numbers_written_as_strings_get_the_pyyaml_hint(key: str, value: str) -> None:
    message = parse_error(entry(**{key: value}))
    assert message.startswith(f"{key}:")
    assert repr(value) in message
    assert "PyYAML" in message


def test_unquoted_exponent_in_yaml_text_is_caught() -> None:
    # PyYAML (YAML 1.1) reads 3e-4 without a decimal point as the string '3e-4'.
    document = yaml.safe_load(f"{ENV_ID}:\n  learning_rate: 3e-4\n")
    assert document[ENV_ID]["learning_rate"] == "3e-4"
    message = parse_error(document)
    assert "learning_rate" in message
    assert "PyYAML" in message


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("n_envs", 1.5),
        ("n_envs", True),
        ("normalize", "yes"),
        ("normalize", 1),
        ("seed", None),
        ("policy", 3),
        ("gamma", "0.99"),
        ("env_kwargs", [1, 2]),
    ],
)
def test_mistyped_values_are_named(key: str, value: Any) -> None:
    message = parse_error(entry(**{key: value}))
    assert message.startswith(f"{key}:")
    assert repr(value) in message


def test_mistyped_nested_value_is_named() -> None:
    message = parse_error(entry(policy_kwargs={"net_arch": [64, "64"]}))
    assert message.startswith("policy_kwargs.net_arch")


def test_policy_kwargs_must_be_a_mapping() -> None:
    assert "policy_kwargs" in parse_error(entry(policy_kwargs="dict(net_arch=[64])"))


def test_bad_activation_fn() -> None:
    message = parse_error(entry(policy_kwargs={"activation_fn": "sigmoid"}))
    assert "activation_fn" in message
    assert "sigmoid" in message


def test_bad_vec_env() -> None:
    message = parse_error(entry(vec_env="threads"))
    assert "vec_env" in message
    assert "threads" in message


@pytest.mark.parametrize(
    "key", ["n_envs", "n_timesteps", "max_episode_steps", "eval_episodes", "n_steps"]
)
def test_zero_counts_are_refused(key: str) -> None:
    message = parse_error(entry(**{key: 0}))
    assert message.startswith(f"{key}:")
    assert ">= 1" in message


@pytest.mark.parametrize(
    "document",
    [
        {ENV_ID: {}, "SquishyDrop-v1": {}},
        {},
        None,
        [{ENV_ID: {}}],
    ],
)
def test_document_must_hold_exactly_one_entry(document: Any) -> None:
    assert "exactly one entry" in parse_error(document)


@pytest.mark.parametrize("value", [[1, 2], "MlpPolicy", None])
def test_entry_must_be_a_mapping(value: Any) -> None:
    message = parse_error({ENV_ID: value})
    assert ENV_ID in message
    assert "mapping" in message


def test_env_id_inside_the_entry_is_refused() -> None:
    message = parse_error(entry(env_id="SquishyDrop-v0", n_envs=2))
    assert message.startswith("env_id:")


def test_missing_config_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="does not exist"):
        load_config(tmp_path / "missing.yaml")


def test_nested_ppo_key_is_refused() -> None:
    # RL Zoo entries are flat; a nested block must be an error, not silently dropped.
    assert "ppo" in parse_error(entry(ppo={"n_steps": 7}))


def test_zero_checkpoint_freq_is_refused() -> None:
    assert "checkpoint_freq" in parse_error(entry(checkpoint_freq=0))


def test_yaml_syntax_error_is_a_value_error(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text(f"{ENV_ID}: {{n_steps: [1,\n")
    with pytest.raises(ValueError, match=r"broken\.yaml"):
        load_config(path)


# --- the command line -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (f"{ENV_ID}:\n  n_stepz: 128\n", "n_stepz"),
        (f"{ENV_ID}:\n  learning_rate: 3e-4\n", "learning_rate"),
        (f"{ENV_ID}:\n  policy_kwargs: {{activation_fn: sigmoid}}\n", "activation_fn"),
    ],
)
def test_cli_with_bad_config_exits_2_with_one_line(tmp_path: Path, text: str, key: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "agents.train_ppo",
            "--config",
            str(path),
            "--run-dir",
            str(tmp_path / "run"),
        ],
        cwd=ROOT,
        env={**os.environ, "SDL_VIDEODRIVER": "dummy"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    assert key in lines[0]
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "run").exists()


# --- checked before any work: what would fail (or silently change) later ------------------


@pytest.mark.parametrize(
    ("keys", "fragments"),
    [
        ({"batch_size": 1}, ["batch_size:", ">= 2"]),
        ({"n_envs": 16, "batch_size": 100}, ["batch_size:", "does not divide", "4096", "such as"]),
        ({"n_envs": 4, "batch_size": 2048}, ["batch_size:", "does not divide", "1024"]),
        ({"n_envs": 10**9}, ["n_envs:", "1024"]),
        ({"vec_env": "subproc", "n_envs": 64}, ["n_envs:", "32", "subproc"]),
        ({"n_envs": 1024, "n_steps": 2048, "batch_size": 2048}, ["n_steps * n_envs", "2097152"]),
        ({"seed": -1}, ["seed:", "2**32 - 1"]),
        ({"seed": 2**32}, ["seed:", "2**32 - 1"]),
        ({"eval_seed": -5}, ["eval_seed:"]),
        ({"video_episodes": 11}, ["video_episodes:", "10"]),
        ({"policy": "CnnPolicy"}, ["policy:", "MlpPolicy"]),
        ({"learning_rate": float("nan")}, ["learning_rate:", "finite", "nan"]),
        ({"learning_rate": 0.0}, ["learning_rate:", "> 0"]),
        ({"gamma": 1.5}, ["gamma:", "[0, 1]"]),
        ({"gae_lambda": -0.1}, ["gae_lambda:", "[0, 1]"]),
        ({"clip_range": 0.0}, ["clip_range:", "> 0"]),
        ({"ent_coef": -0.01}, ["ent_coef:", ">= 0"]),
        ({"vf_coef": float("inf")}, ["vf_coef:", "finite"]),
        ({"max_grad_norm": 0}, ["max_grad_norm:", "> 0"]),
        ({"target_kl": 0.0}, ["target_kl:", "> 0"]),
        ({"policy_kwargs": {"log_std_init": float("nan")}}, ["policy_kwargs.log_std_init:"]),
        ({"policy_kwargs": {"net_arch": [-1]}}, ["policy_kwargs.net_arch[0]:", ">= 1", "-1"]),
        ({"policy_kwargs": {"net_arch": [64, 0]}}, ["policy_kwargs.net_arch[1]:", "0"]),
        ({"policy_kwargs": {"net_arch": {"pi": [8], "vf": [-2]}}}, ["net_arch.vf[0]:"]),
        ({"policy_kwargs": {"net_arch": {"pi": [8], "qf": [8]}}}, ["net_arch.qf:", "pi", "vf"]),
        ({"env_kwargs": {"render_mode": "rgb_array"}}, ["env_kwargs.render_mode:", "set"]),
        ({"env_kwargs": {"max_episode_steps": 5}}, ["env_kwargs.max_episode_steps:", "entry"]),
        ({"env_kwargs": {"num_pegs": 99}}, ["env_kwargs:", "num_pegs", "99"]),
        ({"env_kwargs": {"action_mode": "joystick"}}, ["env_kwargs:", "action_mode"]),
        ({"env_kwargs": {"bogus": 1}}, ["env_kwargs:", "bogus"]),
    ],
)
def test_what_would_fail_later_is_refused_at_parse_time(
    keys: dict[str, Any], fragments: list[str]
) -> None:
    message = parse_error(entry(**keys))
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def test_the_batch_size_may_tile_the_rollout_exactly() -> None:
    assert parse_config(entry(n_envs=4, n_steps=64, batch_size=256)).ppo.batch_size == 256
    assert parse_config(entry(n_envs=3, n_steps=64, batch_size=96)).n_envs == 3


def test_an_entry_for_another_env_is_refused() -> None:
    message = parse_error({"CartPole-v1": {"n_steps": 64}})
    assert message.startswith("CartPole-v1:")
    assert ENV_ID in message


@pytest.mark.parametrize("device", ["cpu", "cpu:0", "auto"])
def test_available_devices_pass_the_pre_flight(device: str) -> None:
    check_device(device)


@pytest.mark.parametrize(
    ("device", "fragment"),
    [("bogus", "not a torch device"), ("meta", "must be 'auto' or of type"), ("cpu:x", "device")],
)
def test_devices_torch_cannot_train_on_are_refused(device: str, fragment: str) -> None:
    with pytest.raises(ValueError, match="device") as caught:
        check_device(device)
    assert fragment in str(caught.value)
    assert repr(device) in str(caught.value)


def test_an_unavailable_cuda_device_is_refused() -> None:
    torch = pytest.importorskip("torch")
    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    with pytest.raises(ValueError, match=r"device: 'cuda:0' is not available here"):
        check_device("cuda:0")


def train_cli(capsys: pytest.CaptureFixture[str], *args: str | Path) -> tuple[int, str]:
    """train_ppo's main in this process: its exit status and stderr."""
    status, _, err = run_main(capsys, train_ppo.main, *args)
    return status, err


BUDGET = {
    "n_timesteps": 64, "n_envs": 2, "n_steps": 32, "batch_size": 64, "n_epochs": 1,
    "eval_freq": 10**6, "eval_episodes": 1, "checkpoint_freq": 10**6, "video_episodes": 0,
}  # fmt: skip
"""A tiny budget under each probe below: should a check regress, the probe trains for
a moment instead of for the shipped 500k steps."""


@pytest.mark.parametrize(
    ("env_id", "keys", "fragment"),
    [
        (ENV_ID, {"device": "bogus"}, "device: 'bogus'"),
        (ENV_ID, {"batch_size": 1}, "batch_size"),
        (ENV_ID, {"policy_kwargs": {"net_arch": [-1]}}, "net_arch"),
        (ENV_ID, {"env_kwargs": {"render_mode": "rgb_array"}}, "env_kwargs.render_mode"),
        (ENV_ID, {"env_kwargs": {"max_episode_steps": 5}}, "env_kwargs.max_episode_steps"),
        (ENV_ID, {"env_kwargs": {"scene": "no_such_scene"}}, "env_kwargs: no bundled scene"),
        (ENV_ID, {"n_envs": 1025}, "n_envs"),
        ("CartPole-v1", {}, "CartPole-v1"),
    ],
)
def test_train_refuses_a_bad_config_with_one_line_before_any_work(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    env_id: str,
    keys: dict[str, Any],
    fragment: str,
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({env_id: {**BUDGET, **keys}}))
    status, stderr = train_cli(capsys, "--config", path, "--run-dir", tmp_path / "run")
    assert status == 2
    assert_one_error_line(stderr, fragment)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("flags", "fragment"),
    [
        (["--seed", "-1"], "--seed"),
        (["--seed", "4294967296"], "seed"),
        (["--total-timesteps", "0"], "--total-timesteps"),
        (["--n-envs", "0"], "--n-envs"),
        (["--n-envs", "ten"], "--n-envs"),
        (["--n-envs", "5000"], "n_envs"),
        (["--n-envs", "3"], "batch_size"),  # a batch of 64 does not tile 3 x 32 transitions
        (["--vec-env", "threads"], "--vec-env"),
        (["--bogus-flag"], "--bogus-flag"),
    ],
)
def test_train_refuses_bad_overrides_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flags: list[str], fragment: str
) -> None:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump({ENV_ID: BUDGET}))
    status, stderr = train_cli(capsys, "--config", path, "--run-dir", tmp_path / "run", *flags)
    assert status == 2
    assert_one_error_line(stderr, fragment)
    assert not (tmp_path / "run").exists()


def test_resume_takes_no_config_or_run_dir(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, stderr = train_cli(capsys, "--resume", tmp_path, "--config", SHIPPED)
    assert status == 2
    assert_one_error_line(stderr, "--config", "--resume")
