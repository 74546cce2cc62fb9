"""SquishyDrop-v0: the single environment, a batch of one over `task.DropTask`."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from squishy_env.render import FrameView, SceneView, body_views
from squishy_env.task import DropTask, TaskConfig

RENDER_MODES = ["human", "rgb_array"]
RENDER_FPS = 60


def make_config(kwargs: dict[str, Any]) -> TaskConfig:
    """A `TaskConfig` from env keyword arguments; `ValueError` naming an unknown one."""
    valid = list(TaskConfig.__dataclass_fields__)
    unknown = sorted(set(kwargs) - set(valid))
    if unknown:
        raise ValueError(
            f"SquishyDrop-v0: unknown argument {unknown[0]!r}; valid arguments: {valid}"
        )
    return TaskConfig(**kwargs)


def check_action(action: Any, space: spaces.Box) -> np.ndarray:
    """`action` as a float64 array of the space's shape; `ValueError` if it is not one.
    (Whether it is finite the task's compiled step checks, before it steps anything.)"""
    array = np.asarray(action, dtype=np.float64)
    if array.shape != space.shape:
        raise ValueError(f"action must have shape {space.shape}, got {array.shape}")
    return array


def observation_space(task: DropTask) -> spaces.Box:
    return spaces.Box(-1.0, 1.0, (task.obs_dim,), np.float32)


def action_space(task: DropTask) -> spaces.Box:
    return spaces.Box(-1.0, 1.0, (task.action_dim,), np.float32)


def scene_view(task: DropTask) -> SceneView:
    """What the renderer needs to know once: the arena, every body's outline and
    springs, and that the first body is the squishy."""
    width, height = float(task.arena[0]), float(task.arena[1])
    return SceneView(
        bounds=(0.0, 0.0, width, height),
        bodies=body_views(task.world.model),
        squishy=0,
        floor=0.0,
    )


def frame_view(task: DropTask, world: int) -> FrameView:
    """A copy of what world `world` looks like now."""
    num_statics = task.world.model.static_ranges.shape[0]
    return FrameView(
        positions=task.state.positions[world].copy(),
        statics=tuple(task.world.static_polygon(world, c).copy() for c in range(num_statics)),
        static_names=task.world.layout.static_names,
        force=task.action_forces()[world],
        strain=float(task.episodes.peak_strain[world]),
    )


class SquishyDropEnv(gym.Env):
    """
    ## Description

    A softbody squishy (a ring blob of 24 rim points and a hub, held by damped springs)
    is dropped from near the top of a closed 10 m x 7.5 m arena. A landing pad (a
    static platform 1.6 m wide and 0.1 m high) sits on the floor at a random x. The
    agent pushes the squishy to land it on the pad, gently. Falling freely it hits the
    floor at about 10 m/s; braking costs force, and the force is capped.

    ## Action Space

    `Box(-1, 1, (2,), float32)`: the horizontal and vertical force on the squishy,
    spread evenly over its points. A full action is 1.5 times the squishy's weight
    (1.5 x 1 kg x 9.81 m/s^2 = 14.7 N with the default scene), so it can brake the fall.
    With `action_mode="points"`: `Box(-1, 1, (2N,), float32)`, one (fx, fy) per point
    (N = 25), each at most 1/N of the full force. Actions are clipped to [-1, 1].

    ## Observation Space

    `Box(-1, 1, (4N + 2,), float32)` (102 by default), every entry in [-1, 1]:

    | index | observation | scaling |
    |---|---|---|
    | 0 .. 2N-1 | point positions x0, y0, x1, y1, ... | x / 10 m * 2 - 1, y / 7.5 m * 2 - 1 |
    | 2N .. 4N-1 | point velocities | v / 10 m/s, clipped to [-1, 1] |
    | 4N | pad centre x | x / 10 m * 2 - 1 |
    | 4N+1 | pad width | width / 10 m |

    With `obs_mode="positions"`: the first 2N entries only.

    ## Rewards

    Each step: `10 * (phi' - phi)`, where phi is minus the distance from the squishy's
    centroid to its resting spot on the pad, in arena diagonals (potential-based
    shaping), minus a control cost `0.05 * mean(action^2)`. At the first touchdown:
    `-0.5` per m/s of impact speed (capped at 30 m/s). When the squishy settles: on
    the pad, a landing bonus `10 * max(0, 1 - impact_speed / 6 m/s)`; off the pad, -5.
    An unstable physics state gives -5. Any one step's reward lies in
    `[-40.05, 30]`; a gentle landing on the pad returns about 10.

    ## Starting State

    The squishy's centre starts at height 5.8 m and a uniformly random x in
    [1.5, 8.5] m (in a scene with other bodies, only where it is clear of their
    starting places), with a velocity uniform in [-1, 1] x [-1, 0] m/s. The pad's centre is
    uniform in [1.2, 8.8] m. `reset(options=...)` can fix `spawn_x`, `spawn_velocity`
    and `pad_x`. With pegs, each peg is placed uniformly in x in [1, 9] m and y in
    [1.8, 4.2] m, clear of the other bodies' starting places; with wind, a steady
    horizontal force uniform in [-wind, wind] N.

    ## Episode End

    Terminated when the squishy has settled: touching the floor or pad with its
    centroid slower than 0.5 m/s for 15 consecutive steps (on or off the pad), or
    when the physics becomes unstable: a non-finite state, or a body (the squishy or
    another of the scene's) turned inside out (`info["physics_unstable"] = True`).
    Truncated after 500 steps (`max_episode_steps`, 8.3 s at 1/60 s per step).

    `info`: `is_success` (settled on the pad with a touchdown speed of at most
    2 m/s), `landing_error` (m, centroid to pad centre), `impact_speed` (m/s, centroid
    speed at first touchdown), `touched_down`, `peak_strain` (largest relative spring
    stretch so far), `physics_unstable` and `max_penetration` (m, the deepest any outline
    point or edge midpoint is inside a collider or another body after the step).

    ## Arguments

    ```python
    gym.make("SquishyDrop-v0", render_mode=None, scene="default",
             action_mode="centroid", obs_mode="full", num_pegs=0, wind=0.0)
    ```

    - `render_mode`: `"rgb_array"` (headless frames) or `"human"` (a window).
    - `scene`: a bundled scene name, a YAML path or a dict; its first body is the
      squishy and its `arena` the box.
    - `action_mode`: `"centroid"` or `"points"`. `obs_mode`: `"full"` or `"positions"`.
    - `num_pegs`: static pegs between the spawn height and the floor (0 to 8).
    - `wind`: the largest steady horizontal wind force, N (0 = off).

    ## Vectorized environment

    `gym.make_vec("SquishyDrop-v0", num_envs=N)` returns `SquishyDropVectorEnv`, which
    steps all N worlds in one simulator call, with the same task code as this class
    (`autoreset_mode` NEXT_STEP by default, SAME_STEP, or DISABLED: the caller resets
    finished worlds with `reset(options={"reset_mask": mask})`).

    ## Version History

    - v0: initial version.
    - v0, 2026-12-18: contacts are held from substep to substep (docs/contacts.md): a
      resting squishy keeps no velocity and does not creep, static friction holds inside
      the friction cone, and bodies get rolling resistance (0.05 unless the scene says
      otherwise); the bundled `balloons` scene has air drag (0.03 N s/m a point) so its
      balloons stop wobbling. Trajectories differ from before wherever something
      touches; the results in the README were re-measured. The id stays v0: the task, its spaces and
      its reward are unchanged.
    - v0, 2026-12-18 (later): the default scene steps with semi-implicit Euler at 10
      substeps instead of velocity Verlet at 8, at the same cost: under the held contacts
      Verlet's bounces came off too fast (2.1 cm from the converged drop at 1.5 s), the
      new default is within 1 cm (docs/accuracy_cost.md). The README's results were
      re-measured; task, spaces and reward unchanged.
    - v0, 2026-12-23: every body has an area floor of a tenth of its rest area unless its
      scene sets another, so a crushed body cannot turn inside out (docs/stability.md,
      F15). The default squishy never comes near it: under random full-force actions
      (64 worlds x 20,000 steps, each action mode) the default env steps bitwise as
      before, so the README's results stand.
    - v0, 2026-12-23: in a scene with several bodies, the body and static contacts run a
      second round per substep (docs/contacts.md, the relax round): bundled `boxes` under
      random agents 41 / 12 mm deep at most (102 / 130 before). The default scene has one
      body: it steps bitwise as before (hashed, as above), so the README's results stand.
    - v0, 2026-12-24: every body with an area floor keeps each of its elements (the
      triangles of its springs: the squishy's hub triangles) above 1% of its rest area,
      so a squashed body cannot fold (docs/contacts.md); body contacts no longer take a
      crossed edge that faces away from the point's own body. The default squishy's
      hardest squashes now meet that floor (under random full-force actions its
      trajectories differ from before): the README's results were re-measured; task,
      spaces and reward unchanged.
    - v0, 2026-12-24 (later): a static collider's corner that a body's edge swept over
      holds that edge even if it ends outside the body (docs/contacts.md): bundled
      `boxes` under random agents 1 mm deep at most (11 before). The default scene steps
      bitwise as before (hashed, as above), so the README's results stand.
    - v0, 2026-12-24 (last): under velocity Verlet and RK4 (a scene's `integrator`) the
      held contacts stop a motion over each force evaluation's kick, h / 2, not the
      whole substep (docs/contacts.md): the `balloons` ring blob now rests under them.
      Semi-implicit Euler, the default, steps bitwise as before, so the README's results
      stand.
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": RENDER_FPS}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.task = DropTask(1, make_config(kwargs))
        self.action_space = action_space(self.task)
        self.observation_space = observation_space(self.task)
        self._all = np.ones(1, dtype=bool)
        self._renderer = None
        self._needs_reset = True
        """Before the first reset and after a terminated step: `step` refuses."""

    def __getstate__(self) -> dict[str, Any]:
        # A copy (deepcopy, pickle) makes its own renderer when it renders: a pygame
        # window or surface is not copied.
        return {**self.__dict__, "_renderer": None}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.task.reset(self._all, [self.np_random], options)
        self._needs_reset = False
        if self.render_mode == "human":
            self.render()
        return self.task.observe()[0], {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise ResetNeeded(
                "SquishyDrop-v0: the episode has ended (or not begun): call reset() before step()"
            )
        action = check_action(action, self.action_space)
        observations, reward, terminated = self.task.step(action[None])
        self._needs_reset = done = bool(terminated[0])
        if self.render_mode == "human":
            self.render()
        return observations[0], float(reward[0]), done, False, self.task.info(0)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to gym.make")
            return None
        if self._renderer is None:
            from squishy_env.render import Renderer

            self._renderer = Renderer(scene_view(self.task), self.render_mode, RENDER_FPS)
        return self._renderer.render(frame_view(self.task, 0))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
