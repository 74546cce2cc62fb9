"""Training configuration: an RL Zoo-style YAML entry validated into dataclasses.

A config file holds one entry keyed by the env id, as RL Zoo's hyperparameter files do:

    SquishyDrop-v0:
      policy: MlpPolicy
      n_envs: 16
      n_timesteps: 500000
      normalize: true
      n_steps: 256          # any PPO argument, by its stable-baselines3 name
      policy_kwargs: {net_arch: [64, 64], activation_fn: tanh}
      env_kwargs: {action_mode: centroid}

Every key is checked: an unknown key or a value of the wrong type is a `ValueError`
naming it. Nothing is evaluated as code (RL Zoo's `policy_kwargs: "dict(...)"` strings
are not accepted; activation functions are named).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")
VEC_ENVS = ("native", "dummy", "subproc")


@dataclass
class PPOArgs:
    """stable-baselines3 PPO arguments (same names and meanings)."""

    learning_rate: float = 3e-4
    """Adam step size."""
    n_steps: int = 256
    """Steps per env per rollout."""
    batch_size: int = 256
    """Minibatch size."""
    n_epochs: int = 10
    """Passes over each rollout."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE bias-variance trade-off."""
    clip_range: float = 0.2
    """PPO clipping parameter."""
    ent_coef: float = 0.0
    """Entropy bonus coefficient."""
    vf_coef: float = 0.5
    """Value loss coefficient."""
    max_grad_norm: float = 0.5
    """Gradient clipping norm."""
    target_kl: float | None = None
    """Stop an update early when the KL divergence exceeds this."""
    use_sde: bool = False
    """Generalised state-dependent exploration."""


@dataclass
class PolicyKwargs:
    """The policy network: `net_arch` (hidden sizes, shared by actor and critic, or a
    mapping {pi: [...], vf: [...]}), `activation_fn` by name, `log_std_init`."""

    net_arch: list[int] | dict[str, list[int]] = field(default_factory=lambda: [64, 64])
    """Hidden layer sizes."""
    activation_fn: str = "tanh"
    """One of ACTIVATIONS."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the Gaussian policy."""
    ortho_init: bool = True
    """Orthogonal initialisation of the weights."""


@dataclass
class TrainConfig:
    """One training run. Field docstrings are the documentation of the YAML keys."""

    env_id: str = "SquishyDrop-v0"
    """The registered env id (the key of the YAML entry)."""
    policy: str = "MlpPolicy"
    """SB3 policy name."""
    n_envs: int = 16
    """Parallel worlds."""
    n_timesteps: int = 500_000
    """Total env steps to train for."""
    normalize: bool = True
    """Wrap in VecNormalize (observations and rewards)."""
    vec_env: str = "native"
    """native (one batched simulator call), dummy or subproc (one env per world)."""
    device: str = "cpu"
    """torch device; MLP policies run best on the CPU."""
    seed: int = 0
    """Seeds the envs (world i gets seed + i), PPO and torch."""
    max_episode_steps: int = 500
    """Truncation length."""
    eval_freq: int = 25_000
    """Env steps between evaluations."""
    eval_episodes: int = 32
    """Episodes per evaluation."""
    eval_seed: int = 10_000
    """Seed of the separate evaluation env."""
    checkpoint_freq: int = 50_000
    """Env steps between checkpoints."""
    video_episodes: int = 3
    """Evaluation episodes recorded in the final GIF (0 = none)."""
    ppo: PPOArgs = field(default_factory=PPOArgs)
    """PPO arguments (written flat in the YAML entry, as in RL Zoo)."""
    policy_kwargs: PolicyKwargs = field(default_factory=PolicyKwargs)
    """The policy network."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of the env (see SquishyDropEnv)."""

    def __post_init__(self) -> None:
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"vec_env: must be one of {list(VEC_ENVS)}, got {self.vec_env!r}")
        if self.policy_kwargs.activation_fn not in ACTIVATIONS:
            raise ValueError(
                f"policy_kwargs.activation_fn: must be one of {list(ACTIVATIONS)}, "
                f"got {self.policy_kwargs.activation_fn!r}"
            )
        positive = (
            "n_envs", "n_timesteps", "max_episode_steps", "eval_freq", "eval_episodes",
            "checkpoint_freq",
        )  # fmt: skip
        for name in positive:
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be >= 1, got {getattr(self, name)}")
        if self.video_episodes < 0:
            raise ValueError(f"video_episodes: must be >= 0, got {self.video_episodes}")
        for name in ("n_steps", "batch_size", "n_epochs"):
            if getattr(self.ppo, name) < 1:
                raise ValueError(f"{name}: must be >= 1, got {getattr(self.ppo, name)}")

    def to_yaml_entry(self) -> dict[str, Any]:
        """The config as an RL Zoo-style entry {env_id: {...}}: loads back to itself."""
        entry = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        entry.pop("env_id")
        entry.update(dataclasses.asdict(entry.pop("ppo")))
        entry["policy_kwargs"] = dataclasses.asdict(self.policy_kwargs)
        return {self.env_id: entry}


def _check_type(where: str, value: Any, annotation: Any) -> Any:
    """`value` if it matches `annotation` (ints are accepted as floats)."""
    origin = typing.get_origin(annotation)
    if dataclasses.is_dataclass(annotation) and isinstance(value, annotation):
        return value
    if origin in (typing.Union, types.UnionType):
        for option in typing.get_args(annotation):
            try:
                return _check_type(where, value, option)
            except ValueError:
                continue
        raise ValueError(f"{where}: expected {annotation}, got {value!r}")
    if annotation is type(None):
        if value is None:
            return None
    elif annotation is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif annotation in (int, bool, str):
        if isinstance(value, annotation) and not (annotation is int and isinstance(value, bool)):
            return value
    elif origin is list:
        (item,) = typing.get_args(annotation)
        if isinstance(value, list):
            return [_check_type(f"{where}[{i}]", v, item) for i, v in enumerate(value)]
    elif origin is dict:
        key_type, value_type = typing.get_args(annotation)
        if isinstance(value, Mapping):
            return {
                _check_type(f"{where} key", k, key_type): _check_type(f"{where}.{k}", v, value_type)
                for k, v in value.items()
            }
    elif annotation is typing.Any:
        return value
    hint = " (PyYAML reads 1e6 as a string: write 1000000)" if isinstance(value, str) else ""
    raise ValueError(f"{where}: expected {_type_name(annotation)}, got {value!r}{hint}")


def _type_name(annotation: Any) -> str:
    return getattr(annotation, "__name__", str(annotation))


def _build(
    cls: type, where: str, values: Mapping[str, Any], allowed: list[str] | None = None
) -> Any:
    hints = typing.get_type_hints(cls)
    names = allowed or [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ValueError(f"{where}{unknown[0]}: unknown key; allowed keys: {names}")
    return cls(**{k: _check_type(f"{where}{k}", v, hints[k]) for k, v in values.items()})


def parse_config(document: Any) -> TrainConfig:
    """A `TrainConfig` from a loaded YAML document {env_id: {key: value, ...}}."""
    if not isinstance(document, Mapping) or len(document) != 1:
        raise ValueError("config: must hold exactly one entry, keyed by the env id")
    ((env_id, entry),) = document.items()
    if not isinstance(entry, Mapping):
        raise ValueError(f"{env_id}: must be a mapping of keys")
    entry = dict(entry)
    ppo_names = {f.name for f in dataclasses.fields(PPOArgs)}
    ppo = _build(PPOArgs, "", {k: entry.pop(k) for k in list(entry) if k in ppo_names})
    policy_kwargs = entry.pop("policy_kwargs", {})
    if not isinstance(policy_kwargs, Mapping):
        raise ValueError(f"policy_kwargs: must be a mapping, got {policy_kwargs!r}")
    policy_kwargs = _build(PolicyKwargs, "policy_kwargs.", policy_kwargs)
    if "env_id" in entry:
        raise ValueError("env_id: give it as the entry's key, not inside the entry")
    # The entry is flat, as in RL Zoo: PPO arguments sit beside the other keys.
    allowed = [f.name for f in dataclasses.fields(TrainConfig) if f.name not in ("env_id", "ppo")]
    config = _build(TrainConfig, "", entry, allowed + sorted(ppo_names))
    return dataclasses.replace(config, env_id=env_id, ppo=ppo, policy_kwargs=policy_kwargs)


def load_config(path: str | Path) -> TrainConfig:
    """Read and validate a config file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"config file {str(path)!r} does not exist")
    try:
        document = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f"{path}: not valid YAML ({error})".replace("\n", " ")) from None
    return parse_config(document)
