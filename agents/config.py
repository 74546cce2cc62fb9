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

Every key is checked before any work: an unknown key, a value of the wrong type or out
of range, or a combination that stable-baselines3 or the env would refuse (or silently
change) later is a `ValueError` naming it. The entry's key must be an env id this
project registers (SquishyDrop-v0); `env_kwargs` are checked by the env's own argument
check (`squishy_env.env.make_config`); `device` needs torch, so `check_device` checks it
in a pre-flight, not at parse time (importing torch takes seconds). Nothing is evaluated
as code (RL Zoo's `policy_kwargs: "dict(...)"` strings are not accepted; activation
functions are named).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from squishy_env import ENV_ID

ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")
VEC_ENVS = ("native", "dummy", "subproc")
ENV_IDS = (ENV_ID,)
"""The env ids this project registers: the only keys a config entry may have."""
POLICIES = ("MlpPolicy",)
"""SB3 policies for a flat Box observation (CnnPolicy needs images, MultiInputPolicy dicts)."""
DEVICE_TYPES = ("cpu", "cuda", "mps")
"""torch device types stable-baselines3 trains on (besides "auto")."""
MAX_SEED = 2**32 - 1
"""SB3 seeds NumPy's global generator with the seed, which takes at most 2**32 - 1."""
MAX_N_ENVS = 1024
"""Worlds per run. The native env's throughput grows little past 256 worlds on this
project's 2 cores (docs/performance.md); 4x that leaves room for bigger machines, and far more
only makes each rollout longer and its buffer larger."""
MAX_SUBPROC_ENVS = 32
"""Worlds with vec_env: subproc, one process each (about 170 MiB resident apiece)."""
MAX_ROLLOUT = 2**20
"""Transitions per rollout (n_steps * n_envs): SB3's buffer holds about 440 bytes of each
(observations, actions, values, ...) and copies it while training, so 2**20 is already
about 1 GiB."""
MAX_VIDEO_EPISODES = 10
"""The GIF's frames are kept in memory until it is written: up to 250 frames of 1.4 MB
per episode."""
ENV_KWARGS_ELSEWHERE = {
    "render_mode": "the tools set it (training is headless; the GIF renders with rgb_array)",
    "max_episode_steps": "it is a key of the entry itself, beside env_kwargs",
}
"""Env arguments that do not belong in env_kwargs, and where they go instead."""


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

    def __post_init__(self) -> None:
        for name in ("n_steps", "batch_size", "n_epochs"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be >= 1, got {getattr(self, name)}")
        _check_range("learning_rate", self.learning_rate, low=0.0, low_open=True)
        _check_range("gamma", self.gamma, low=0.0, high=1.0)
        _check_range("gae_lambda", self.gae_lambda, low=0.0, high=1.0)
        _check_range("clip_range", self.clip_range, low=0.0, low_open=True)
        _check_range("ent_coef", self.ent_coef, low=0.0)
        _check_range("vf_coef", self.vf_coef, low=0.0)
        _check_range("max_grad_norm", self.max_grad_norm, low=0.0, low_open=True)
        if self.target_kl is not None:
            _check_range("target_kl", self.target_kl, low=0.0, low_open=True)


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

    def __post_init__(self) -> None:
        if self.activation_fn not in ACTIVATIONS:
            raise ValueError(
                f"policy_kwargs.activation_fn: must be one of {list(ACTIVATIONS)}, "
                f"got {self.activation_fn!r}"
            )
        layers = self.net_arch if isinstance(self.net_arch, dict) else {"": self.net_arch}
        unknown = sorted(set(layers) - {"", "pi", "vf"})
        if unknown:
            # SB3 reads only pi and vf and would drop any other key without a word.
            raise ValueError(
                f"policy_kwargs.net_arch.{unknown[0]}: unknown key; allowed keys: ['pi', 'vf']"
            )
        for head, sizes in layers.items():
            where = f"policy_kwargs.net_arch{f'.{head}' if head else ''}"
            for i, size in enumerate(sizes):
                if size < 1:
                    raise ValueError(f"{where}[{i}]: a layer needs >= 1 unit, got {size}")
        _check_range("policy_kwargs.log_std_init", self.log_std_init)


@dataclass
class TrainConfig:
    """One training run. Field docstrings are the documentation of the YAML keys."""

    env_id: str = "SquishyDrop-v0"
    """The registered env id (the key of the YAML entry)."""
    policy: str = "MlpPolicy"
    """SB3 policy name."""
    n_envs: int = 16
    """Parallel worlds: at most MAX_N_ENVS (MAX_SUBPROC_ENVS with vec_env subproc), and
    n_steps * n_envs must be a whole number of minibatches of batch_size."""
    n_timesteps: int = 500_000
    """Total env steps to train for."""
    normalize: bool = True
    """Wrap in VecNormalize (observations and rewards)."""
    vec_env: str = "native"
    """native (one batched simulator call), dummy or subproc (one env per world)."""
    device: str = "cpu"
    """torch device ("cpu", "cuda[:i]", "mps" or "auto"); MLP policies run best on the
    CPU. `check_device` refuses one this machine lacks, before training starts."""
    seed: int = 0
    """Seeds the envs (world i gets seed + i), PPO and torch; 0 to 2**32 - 1."""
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
    """Keyword arguments of the env (see SquishyDropEnv), checked by the env's own
    argument check; not render_mode or max_episode_steps (see ENV_KWARGS_ELSEWHERE)."""

    def __post_init__(self) -> None:
        if self.env_id not in ENV_IDS:
            raise ValueError(
                f"{self.env_id}: not an env this project registers; the entry's key must be "
                f"one of {list(ENV_IDS)}"
            )
        if self.policy not in POLICIES:
            raise ValueError(f"policy: must be one of {list(POLICIES)}, got {self.policy!r}")
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"vec_env: must be one of {list(VEC_ENVS)}, got {self.vec_env!r}")
        positive = (
            "n_envs", "n_timesteps", "max_episode_steps", "eval_freq", "eval_episodes",
            "checkpoint_freq",
        )  # fmt: skip
        for name in positive:
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be >= 1, got {getattr(self, name)}")
        max_envs = MAX_SUBPROC_ENVS if self.vec_env == "subproc" else MAX_N_ENVS
        if self.n_envs > max_envs:
            raise ValueError(
                f"n_envs: at most {max_envs} with vec_env {self.vec_env}, got {self.n_envs}"
            )
        for name in ("seed", "eval_seed"):
            if not 0 <= getattr(self, name) <= MAX_SEED:
                raise ValueError(f"{name}: must be in [0, 2**32 - 1], got {getattr(self, name)}")
        if not 0 <= self.video_episodes <= MAX_VIDEO_EPISODES:
            raise ValueError(
                f"video_episodes: must be in [0, {MAX_VIDEO_EPISODES}], got {self.video_episodes}"
            )
        self._check_rollout()
        check_env_kwargs(self.env_kwargs, "env_kwargs")

    def _check_rollout(self) -> None:
        """batch_size against the rollout of n_steps * n_envs transitions: SB3 asserts
        batch_size > 1, and only warns when the minibatches do not tile the rollout (a
        batch_size above it trains on smaller batches than asked); here both are errors."""
        rollout = self.ppo.n_steps * self.n_envs
        shape = f"n_steps * n_envs = {self.ppo.n_steps} * {self.n_envs} = {rollout}"
        if rollout > MAX_ROLLOUT:
            raise ValueError(f"n_steps * n_envs: at most {MAX_ROLLOUT} transitions, got {shape}")
        if self.ppo.batch_size < 2:
            raise ValueError(f"batch_size: must be >= 2 (SB3), got {self.ppo.batch_size}")
        if rollout % self.ppo.batch_size:
            divisors = [d for d in range(2, rollout + 1) if rollout % d == 0]
            nearest = min(divisors, key=lambda d: abs(d - self.ppo.batch_size))
            raise ValueError(
                f"batch_size: {self.ppo.batch_size} does not divide the rollout of {shape} "
                f"transitions into whole minibatches; use a divisor such as {nearest}"
            )

    def to_yaml_entry(self) -> dict[str, Any]:
        """The config as an RL Zoo-style entry {env_id: {...}}: loads back to itself."""
        entry = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        entry.pop("env_id")
        entry.update(dataclasses.asdict(entry.pop("ppo")))
        entry["policy_kwargs"] = dataclasses.asdict(self.policy_kwargs)
        return {self.env_id: entry}


def _check_range(
    name: str,
    value: float,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
) -> None:
    """ValueError naming `name` unless `value` is finite and within [low, high] (or
    (low, high] with `low_open`)."""
    below = value <= low if low_open else value < low
    if math.isfinite(value) and not below and value <= high:
        return
    if math.isfinite(high):
        bounds = f" in {'(' if low_open else '['}{low:g}, {high:g}]"
    elif math.isfinite(low):
        bounds = f" {'>' if low_open else '>='} {low:g}"
    else:
        bounds = ""
    raise ValueError(f"{name}: must be a finite number{bounds}, got {value!r}")


def check_env_kwargs(
    env_kwargs: Mapping[str, Any],
    where: str,
    elsewhere: Mapping[str, str] = ENV_KWARGS_ELSEWHERE,
) -> None:
    """ValueError naming `where` unless `env_kwargs` are valid SquishyDrop-v0 arguments
    for the tools: the env's own check, and none of the arguments in `elsewhere`, which
    maps each to where it goes instead."""
    for key, home in elsewhere.items():
        if key in env_kwargs:
            raise ValueError(f"{where}.{key}: does not belong here: {home}")
    from squishy_env.env import make_config

    try:
        make_config(dict(env_kwargs))
    except (ValueError, TypeError) as error:
        raise ValueError(f"{where}: {error}") from None


def check_device(device: str) -> None:
    """ValueError unless torch can train on `device` on this machine ("auto" lets SB3
    pick). Imports torch (seconds), so it runs as a pre-flight, not at parse time."""
    if device == "auto":
        return
    import torch

    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError) as error:
        raise ValueError(f"device: {device!r} is not a torch device ({error})") from None
    if parsed.type not in DEVICE_TYPES:
        raise ValueError(f"device: must be 'auto' or of type {list(DEVICE_TYPES)}, got {device!r}")
    try:
        torch.empty(1, device=parsed)
    except (RuntimeError, AssertionError, NotImplementedError) as error:
        reason = str(error).strip().splitlines()[0]
        raise ValueError(f"device: {device!r} is not available here ({reason})") from None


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
    cls: type,
    where: str,
    values: Mapping[str, Any],
    allowed: list[str] | None = None,
    built: Mapping[str, Any] | None = None,
) -> Any:
    """`cls` from `values`, each checked against its type hint, plus the `built` fields
    (already checked); an unknown key (not in `allowed`) is a ValueError naming it."""
    hints = typing.get_type_hints(cls)
    names = allowed or [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ValueError(f"{where}{unknown[0]}: unknown key; allowed keys: {names}")
    checked = {k: _check_type(f"{where}{k}", v, hints[k]) for k, v in values.items()}
    return cls(**checked, **(built or {}))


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
    built = {"env_id": env_id, "ppo": ppo, "policy_kwargs": policy_kwargs}
    return _build(TrainConfig, "", entry, allowed + sorted(ppo_names), built)


def load_config(path: str | Path, keys: Collection[str] | None = None) -> TrainConfig:
    """Read and validate a config file; with `keys`, only those keys of its entry (the
    others at their defaults), so that a run's config.yaml can be read for what
    evaluation needs even if a later version checks its training keys more strictly."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"config file {str(path)!r} does not exist")
    try:
        document = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f"{path}: not valid YAML ({error})".replace("\n", " ")) from None
    if keys is not None and isinstance(document, Mapping) and len(document) == 1:
        ((env_id, entry),) = document.items()
        if isinstance(entry, Mapping):
            document = {env_id: {k: v for k, v in entry.items() if k in keys}}
    return parse_config(document)
