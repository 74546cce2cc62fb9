"""SquishyDropVectorEnv: N worlds of SquishyDrop-v0 stepped in one simulator call.

The task logic is `task.DropTask`, the same code the single env runs with N = 1.
Finished worlds are reset with boolean masks, in NEXT_STEP mode (Gymnasium's
default: the step after an episode ends resets that world and returns its first
observation with reward 0), SAME_STEP mode (reset at once; the last observation
and info go in `info["final_obs"]` and `info["final_info"]`) or DISABLED mode (the
caller resets the finished worlds with `reset(options={"reset_mask": mask})`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from squishy_env.env import (
    RENDER_FPS,
    action_space,
    check_action,
    frame_view,
    make_config,
    observation_space,
    scene_view,
)
from squishy_env.task import DropTask

SUPPORTED_AUTORESET_MODES = (
    AutoresetMode.NEXT_STEP,
    AutoresetMode.SAME_STEP,
    AutoresetMode.DISABLED,
)


class SquishyDropVectorEnv(VectorEnv):
    """`num_envs` SquishyDrop-v0 worlds in one batch; see `SquishyDropEnv` for the task.

    Args:
        num_envs: number of worlds.
        max_episode_steps: truncation length (500 when made with `gym.make_vec`).
        render_mode: `"rgb_array"` (a tuple of frames, one per world) or None.
        autoreset_mode: `AutoresetMode.NEXT_STEP` (default), `SAME_STEP` or `DISABLED`
            (or their string values). In DISABLED mode a finished world stays finished
            until the caller resets it with `reset(options={"reset_mask": mask})`;
            stepping it before that raises `ResetNeeded` (SyncVectorEnv asserts).
        **kwargs: the env's arguments (scene, action_mode, obs_mode, num_pegs, wind).
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": RENDER_FPS,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int = 500,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        # First: Gymnasium 1.2's VectorEnv.__del__ closes an env whose __init__ raised.
        self._renderers: list = []
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if not isinstance(max_episode_steps, int) or max_episode_steps < 1:
            raise ValueError(
                f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}"
            )
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"the vector env renders 'rgb_array' only, got {render_mode!r}")
        mode = AutoresetMode(autoreset_mode)
        if mode not in SUPPORTED_AUTORESET_MODES:
            raise ValueError(
                f"autoreset_mode must be one of {[m.value for m in SUPPORTED_AUTORESET_MODES]}"
            )
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        self.autoreset_mode = mode
        self.task = DropTask(num_envs, make_config(kwargs))
        self.single_action_space = action_space(self.task)
        self.single_observation_space = observation_space(self.task)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._rngs = [seeding.np_random()[0] for _ in range(num_envs)]
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self._needs_reset = np.zeros(num_envs, dtype=bool)
        self._started = False
        """Whether `reset` has run: `step` refuses before it."""

    def __getstate__(self) -> dict[str, Any]:
        # A copy (deepcopy, pickle) makes its own renderer when it renders.
        return {**self.__dict__, "_renderers": []}

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every world, or with `options["reset_mask"]` (bool (N,), at least one
        True) only those it marks, in any autoreset mode, as SyncVectorEnv does. An int
        seed s seeds world i with s + i; a list gives one seed per world; None keeps each
        world's generator. Returns observations (N, obs_dim) of every world and `{}`."""
        mask = np.ones(self.num_envs, dtype=bool)
        if isinstance(options, Mapping) and "reset_mask" in options:
            if not self._started:
                raise ValueError("options['reset_mask']: the first reset() resets every world")
            mask = self._reset_mask(options["reset_mask"])
        for i, s in enumerate(self._seeds(seed)):
            if s is not None and mask[i]:
                self._rngs[i] = seeding.np_random(s)[0]
        self._reset_worlds(mask, options)
        self._started = True
        return self.task.observe(), {}

    def _reset_mask(self, mask: Any) -> np.ndarray:
        """`mask` if it is what SyncVectorEnv accepts as a reset mask, else ValueError."""
        where = "options['reset_mask']"
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_:
            raise ValueError(f"{where}: must be a NumPy array of dtype bool, got {mask!r:.80}")
        if mask.shape != (self.num_envs,):
            raise ValueError(f"{where}: must have shape ({self.num_envs},), got {mask.shape}")
        if not mask.any():
            raise ValueError(f"{where}: must mark at least one world, got no True value")
        return mask.copy()

    def _seeds(self, seed: int | list[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, int):
            return [seed + i for i in range(self.num_envs)]
        if len(seed) != self.num_envs:
            raise ValueError(f"expected {self.num_envs} seeds, got {len(seed)}")
        return list(seed)

    def _reset_worlds(self, mask: np.ndarray, options: dict[str, Any] | None) -> None:
        self.task.reset(mask, self._rngs, options)
        self._elapsed[mask] = 0
        self._needs_reset[mask] = False

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every world. Returns observations (N, obs_dim), rewards (N,),
        terminations (N,), truncations (N,) and infos (arrays (N,) with `_key` masks).
        `ResetNeeded` before the first `reset`."""
        if not self._started:
            raise ResetNeeded("SquishyDropVectorEnv: call reset() before step()")
        actions = check_action(actions, self.action_space)
        if self.autoreset_mode == AutoresetMode.DISABLED and self._needs_reset.any():
            raise ResetNeeded(
                f"SquishyDropVectorEnv: worlds {np.flatnonzero(self._needs_reset).tolist()} "
                "have ended: with autoreset_mode DISABLED, reset them with "
                "reset(options={'reset_mask': mask}) before step()"
            )
        # All worlds step in one call; a world due for a NEXT_STEP reset is reset
        # afterwards, which discards its step, as if it had not run.
        restarting = self._needs_reset.copy()
        observations, reward, terminated = self.task.step(actions)
        infos = self.task.infos()  # before any reset below starts a new episode
        self._elapsed += 1
        # As Gymnasium's TimeLimit: the last allowed step is truncated, terminated or not.
        truncated = self._elapsed >= self.max_episode_steps
        stepped = ~restarting
        infos = _with_masks(infos, stepped)
        if restarting.any():
            self._reset_worlds(restarting, None)
            reward[restarting] = 0.0
            terminated[restarting] = False
            truncated[restarting] = False
            observations = self.task.observe()
        done = terminated | truncated
        if self.autoreset_mode != AutoresetMode.SAME_STEP:
            self._needs_reset = done
            return observations, reward, terminated, truncated, infos
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = observations[i]
            infos = {
                **_with_masks(dict(infos), ~done),
                "final_obs": final_obs,
                "_final_obs": done,
                "final_info": _with_masks({k: v for k, v in infos.items() if k[0] != "_"}, done),
                "_final_info": done,
            }
            self._reset_worlds(done, None)
            observations = self.task.observe()  # the reset worlds' first observations
        return observations, reward, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            return None
        from squishy_env.render import Renderer

        if not self._renderers:
            self._renderers = [Renderer(scene_view(self.task), "rgb_array", RENDER_FPS)]
        renderer = self._renderers[0]
        return tuple(renderer.render(frame_view(self.task, i)) for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        for renderer in self._renderers:
            renderer.close()
        self._renderers = []


def _with_masks(infos: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, np.ndarray]:
    """Gymnasium's vector info layout: each key's array, and `_key` saying which
    worlds it holds."""
    values = {k: v for k, v in infos.items() if not k.startswith("_")}
    return {**values, **{f"_{k}": mask.copy() for k in values}}
