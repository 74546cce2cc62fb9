"""SquishyDropSB3VecEnv: stable-baselines3's `VecEnv` over one `SquishyDropVectorEnv`.

SB3 accepts only its own `VecEnv`, so this thin adapter turns the Gymnasium vector env
(made with `autoreset_mode=SAME_STEP`, so all N worlds still step in one simulator call)
into SB3's contract:

- `reset()` returns the observations, float32 (N, obs_dim); the per-world reset infos
  go in `reset_infos`. The seeds set by `seed(s)` (world i gets s + i) and the options
  set by `set_options` are used by the next `reset()` only, then forgotten, as in SB3's
  `DummyVecEnv`.
- `step_wait()` returns (obs, rewards float32 (N,), dones bool (N,), infos: N dicts).
  A finished world is reset in the same step; its info holds `terminal_observation`
  (the episode's last observation) and the info of its final step. Every info holds
  `TimeLimit.truncated` (True iff truncated and not terminated) and the env's info keys
  (`is_success`, `landing_error`, ...) as plain Python values.
- `observation_space` and `action_space` are the single-world spaces.

There are no sub-env objects, so `get_attr`, `set_attr` and `env_method` map SB3's
per-env calls onto the one vector env (see each method for what is supported); other
names raise `AttributeError` or `NotImplementedError` naming the attribute.

Example::

    venv = SquishyDropSB3VecEnv(8, seed=0, max_episode_steps=500)
    model = stable_baselines3.PPO("MlpPolicy", venv, device="cpu")
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from squishy_env.vector_env import SquishyDropVectorEnv

PER_WORLD_ATTRIBUTES = ("render_mode", "observation_space", "action_space", "np_random")
"""`get_attr` names with a per-world meaning: the render mode, the single-world spaces
and world i's random generator (what a single env's attribute of that name holds)."""

WORLD_ARRAYS = (
    "pad_x",
    "wind",
    "touched_down",
    "impact_speed",
    "settled_steps",
    "peak_strain",
    "centroid_velocity",
)
"""`get_attr` names of the task's per-world arrays (`DropTask.pad_x`, `wind` and the
fields of `DropTask.episodes`; first axis = world): world i gets a copy of entry i."""

ADAPTER_METHODS = ("reset", "step", "close")
"""Vector env methods that `env_method` refuses: calling them behind the adapter's back
would desynchronise it; call the adapter's own methods instead."""

_VECTOR_INFO_KEYS = ("final_obs", "final_info")


class SquishyDropSB3VecEnv(VecEnv):
    """SB3 `VecEnv` over one `SquishyDropVectorEnv` with same-step autoreset.

    Args:
        num_envs: number of worlds N.
        seed: if given, the first `reset()` seeds world i with `seed + i` (as
            `VecEnv.seed(seed)` does); None leaves the worlds randomly seeded.
        max_episode_steps: truncation length of every episode.
        render_mode: `"rgb_array"` (frames from `get_images()` / `render()`) or None.
        **env_kwargs: SquishyDrop-v0's arguments (scene, action_mode, obs_mode,
            num_pegs, wind).
    """

    def __init__(
        self,
        num_envs: int,
        seed: int | None = None,
        max_episode_steps: int = 500,
        render_mode: str | None = None,
        **env_kwargs: Any,
    ) -> None:
        if "autoreset_mode" in env_kwargs:
            raise TypeError(
                "SquishyDropSB3VecEnv: autoreset_mode is fixed to SAME_STEP (SB3's contract); "
                "do not pass it"
            )
        # The wrapped Gymnasium vector env (N worlds, same-step autoreset).
        self.vector_env = SquishyDropVectorEnv(
            num_envs=num_envs,
            max_episode_steps=max_episode_steps,
            render_mode=render_mode,
            autoreset_mode=AutoresetMode.SAME_STEP,
            **env_kwargs,
        )
        self._actions: np.ndarray | None = None
        super().__init__(
            num_envs,
            self.vector_env.single_observation_space,
            self.vector_env.single_action_space,
        )
        self.metadata = {**self.metadata, "render_fps": self.vector_env.metadata["render_fps"]}
        if seed is not None:
            self.seed(seed)

    # --- reset and step ------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        """Reset every world with the seeds of `seed()` and the options of
        `set_options()` (both used once), and return the observations (N, obs_dim).

        The vector env takes one options dict for all worlds, so per-world options must
        be equal (`ValueError` otherwise)."""
        seeds = None
        if any(s is not None for s in self._seeds):
            seeds = [None if s is None else int(s) for s in self._seeds]
        obs, info = self.vector_env.reset(seed=seeds, options=self._common_options())
        self.reset_infos = _split_infos(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        self._actions = None
        return obs

    def _common_options(self) -> dict[str, Any] | None:
        first = self._options[0]
        if not all(_same_options(first, other) for other in self._options[1:]):
            raise ValueError(
                "SquishyDropSB3VecEnv: the worlds reset together and share one options "
                f"dict; got different options per world: {self._options}"
            )
        return dict(first) if first else None

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions (N, act_dim) for `step_wait()`; the vector env checks them."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step all worlds; finished ones reset at once.

        Returns obs float32 (N, obs_dim), rewards float32 (N,), dones bool (N,) and N
        info dicts; a done world's info holds its final step's info values,
        `terminal_observation` and `TimeLimit.truncated`."""
        if self._actions is None:
            raise RuntimeError("SquishyDropSB3VecEnv: step_wait() called without step_async()")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, info = self.vector_env.step(actions)
        dones = terminated | truncated
        infos = _split_infos(info, self.num_envs)
        if dones.any():
            final_infos = _split_infos(info["final_info"], self.num_envs)
            for i in np.flatnonzero(dones):
                infos[i].update(final_infos[i])
                infos[i]["terminal_observation"] = np.array(info["final_obs"][i], copy=True)
                self.reset_infos[i] = {}
        for world_info, cut in zip(infos, (truncated & ~terminated).tolist(), strict=True):
            world_info["TimeLimit.truncated"] = cut
        return obs, rewards.astype(np.float32), dones.astype(bool), infos

    def close(self) -> None:
        """Close the vector env and its renderer (safe to call twice)."""
        self.vector_env.close()

    # --- rendering -----------------------------------------------------------------

    def get_images(self) -> Sequence[np.ndarray | None]:
        """N frames (H, W, 3) uint8 with `render_mode="rgb_array"`, else N Nones (with a
        warning, as `DummyVecEnv` does). `render()` (SB3's base) tiles them."""
        if self.render_mode != "rgb_array":
            warnings.warn(
                f"The render mode is {self.render_mode}, but get_images() needs 'rgb_array'.",
                stacklevel=2,
            )
            return [None] * self.num_envs
        return list(self.vector_env.render())

    # --- SB3's per-env attribute access --------------------------------------------

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """One value per index. Supported, in this order:

        - `render_mode`, `observation_space`, `action_space` (single-world spaces) and
          `np_random` (world i's generator);
        - the task's per-world arrays `WORLD_ARRAYS` (world i's entry, copied);
        - any other public attribute of the vector env (e.g. `max_episode_steps`,
          `metadata`, `spec`), then of its `DropTask` (e.g. `config`, `obs_dim`,
          `max_force`): the same shared object for every index.

        Raises `AttributeError` naming the attribute otherwise."""
        worlds = self._world_indices(indices)
        if attr_name == "render_mode":
            return [self.vector_env.render_mode for _ in worlds]
        if attr_name == "observation_space":
            return [self.vector_env.single_observation_space for _ in worlds]
        if attr_name == "action_space":
            return [self.vector_env.single_action_space for _ in worlds]
        if attr_name == "np_random":
            # The worlds' own generators (the vector env's `np_random` drives none of them).
            return [self.vector_env._rngs[i] for i in worlds]
        task = self.vector_env.task
        if attr_name in WORLD_ARRAYS:
            owner = task.episodes if attr_name in task.episodes._fields else task
            values = getattr(owner, attr_name)
            return [values[i].copy() for i in worlds]
        if not attr_name.startswith("_"):
            for owner in (self.vector_env, task):
                if hasattr(owner, attr_name):
                    value = getattr(owner, attr_name)
                    return [value for _ in worlds]
        raise AttributeError(
            f"SquishyDropSB3VecEnv.get_attr: no attribute {attr_name!r} on the vector env or "
            f"its task (per-world: {[*PER_WORLD_ATTRIBUTES, *WORLD_ARRAYS]}; shared: public "
            "attributes of SquishyDropVectorEnv and DropTask)"
        )

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an existing public attribute of the vector env (e.g. `max_episode_steps`)
        for all worlds at once: `indices` must be None or every world.

        Per-world attributes (`PER_WORLD_ATTRIBUTES`, `WORLD_ARRAYS`) and the task's
        attributes cannot be set (`NotImplementedError`); unknown names raise
        `AttributeError`."""
        if attr_name in PER_WORLD_ATTRIBUTES or attr_name in WORLD_ARRAYS or attr_name == "task":
            raise NotImplementedError(
                f"SquishyDropSB3VecEnv.set_attr: {attr_name!r} cannot be set: it belongs to "
                "the worlds' state or spaces, fixed at construction or drawn at reset"
            )
        if attr_name.startswith("_") or not hasattr(self.vector_env, attr_name):
            raise AttributeError(
                f"SquishyDropSB3VecEnv.set_attr: the vector env has no public attribute "
                f"{attr_name!r}"
            )
        self._require_all_worlds(indices, f"set_attr({attr_name!r})")
        setattr(self.vector_env, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """One result per index. Supported:

        - `render`: world i's frame (None without `render_mode="rgb_array"`);
        - any other public method of the vector env, except `ADAPTER_METHODS`: it acts on
          all worlds at once, so `indices` must be None or every world; it is called
          once and its result repeated per index.

        Raises `AttributeError` naming the method otherwise."""
        worlds = self._world_indices(indices)
        if method_name == "render":
            if self.render_mode != "rgb_array":
                return [None for _ in worlds]
            frames = self.vector_env.render()
            return [frames[i] for i in worlds]
        if method_name in ADAPTER_METHODS:
            raise NotImplementedError(
                f"SquishyDropSB3VecEnv.env_method: {method_name!r} would bypass the adapter; "
                f"call SquishyDropSB3VecEnv.{method_name}() instead"
            )
        method = (
            None if method_name.startswith("_") else getattr(self.vector_env, method_name, None)
        )
        if not callable(method):
            raise AttributeError(
                f"SquishyDropSB3VecEnv.env_method: the vector env has no method {method_name!r}"
            )
        self._require_all_worlds(indices, f"env_method({method_name!r})")
        result = method(*method_args, **method_kwargs)
        return [result for _ in worlds]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """Always False: the worlds are not gym envs, so no gym wrapper wraps them."""
        return [False for _ in self._world_indices(indices)]

    def _world_indices(self, indices: VecEnvIndices) -> list[int]:
        worlds = [int(i) for i in self._get_indices(indices)]
        for i in worlds:
            if not 0 <= i < self.num_envs:
                raise IndexError(
                    f"SquishyDropSB3VecEnv: world index {i} out of range for {self.num_envs}"
                )
        return worlds

    def _require_all_worlds(self, indices: VecEnvIndices, what: str) -> None:
        if sorted(self._world_indices(indices)) != list(range(self.num_envs)):
            raise NotImplementedError(
                f"SquishyDropSB3VecEnv.{what}: acts on all worlds of the one vector env; "
                f"indices must be None or all of range({self.num_envs}), got {indices!r}"
            )


def _split_infos(info: dict[str, Any], num_envs: int) -> list[dict[str, Any]]:
    """Gymnasium's vector info (arrays (N,) with `_key` masks) as N dicts of plain Python
    values, leaving out the same-step autoreset's `final_obs` and `final_info`."""
    infos: list[dict[str, Any]] = [{} for _ in range(num_envs)]
    everyone = range(num_envs)
    for key, values in info.items():
        if key.startswith("_") or key in _VECTOR_INFO_KEYS:
            continue
        mask = info.get(f"_{key}")
        worlds = everyone if mask is None or mask.all() else np.flatnonzero(mask).tolist()
        # One tolist() per key, not an item() per world: a third of a 16-world step's
        # time in PPO went to building these dicts.
        plain = values.tolist() if isinstance(values, np.ndarray) else list(values)
        for i in worlds:
            infos[i][key] = plain[i]
    return infos


def _same_options(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
