"""Throughput of SquishyDrop-v0 beside the engines users would pick instead, one run.

    python benchmarks/env_throughput.py [--repeats 5] [--block-seconds 0.5] [--skip-ppo]

Prints a Markdown table (paste it into docs/performance.md) of:
- single env steps/s through `gym.make` (default wrappers, random actions), ours vs
  LunarLanderContinuous-v3 (Box2D) and Pendulum-v1;
- vector env steps/s, the native `gym.make_vec` vs `SyncVectorEnv` over single envs,
  at 1, 16, 64 and 256 worlds;
- physics point-substeps/s at 256 worlds (both cores) vs a pymunk softbody of the same
  size (25 masses, the same 72 damped springs, floor contact) stepped at the same rate;
- the share of wall time PPO spends inside the env (a timing VecEnv wrapper);
- start-up: import to first step with numba's cache warm, and cold;
- resident memory over 10^6 world-steps.
Every rate is the median of `--repeats` timed blocks, all in this one run; the single
envs, and each native / Sync pair, run their blocks in turn, and their ratios are the
median of the per-round ratios (this machine's speed drifts by up to 1.7x). Peers are
optional installs: `pip install "gymnasium[box2d]" pymunk`; a missing one prints n/a.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import squishy_env  # noqa: F401  (registers SquishyDrop-v0)
from squishy_env.physics import load_scene


def median_rate(run_block: Callable[[], int], repeats: int) -> float:
    """Median over `repeats` of (work units done by run_block) / seconds."""
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        units = run_block()
        rates.append(units / (time.perf_counter() - start))
    return statistics.median(rates)


def calibrate(step: Callable[[], None], seconds: float) -> int:
    """How many calls of `step` take about `seconds`."""
    start, calls = time.perf_counter(), 0
    while time.perf_counter() - start < 0.1:
        step()
        calls += 1
    return max(1, int(calls * seconds / (time.perf_counter() - start)))


# --- single envs ----------------------------------------------------------------------


def block_runner(
    step: Callable[[], None], units_per_step: int, seconds: float
) -> Callable[[], float]:
    """A function that runs about `seconds` of `step` and returns the rate, units/s."""
    n = calibrate(step, seconds)

    def run() -> float:
        start = time.perf_counter()
        for _ in range(n):
            step()
        return n * units_per_step / (time.perf_counter() - start)

    return run


def interleaved_rates(
    runners: list[Callable[[], float]], repeats: int
) -> tuple[list[float], list[float]]:
    """Blocks of each runner in turn, `repeats` rounds, so that this machine's drifting
    speed affects each alike. Returns each runner's median rate, and the median over
    the rounds of runner 0's rate over each runner's rate in the same round."""
    rates: list[list[float]] = [[] for _ in runners]
    for _ in range(repeats):
        for k, run in enumerate(runners):
            rates[k].append(run())
    ratios = [statistics.median(a / b for a, b in zip(rates[0], r, strict=True)) for r in rates]
    return [statistics.median(r) for r in rates], ratios


def single_env_step(env_id: str) -> Callable[[], None] | None:
    """A function that steps `gym.make(env_id)` once with a random action (resetting at
    an episode's end), after 200 warm-up steps; None if the env is not installed."""
    try:
        env = gym.make(env_id)
    except Exception:  # an optional peer that is not installed
        return None
    env.action_space.seed(0)
    env.reset(seed=0)
    actions = [env.action_space.sample() for _ in range(1000)]
    counter = [0]

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(actions[counter[0] % 1000])
        counter[0] += 1
        if terminated or truncated:
            env.reset()

    for _ in range(200):
        step()
    return step


def single_env_runner(env_id: str, seconds: float) -> Callable[[], float] | None:
    """A block runner of `gym.make(env_id)` with random actions (None if the env is
    not installed)."""
    step = single_env_step(env_id)
    return None if step is None else block_runner(step, 1, seconds)


def single_env_split(repeats: int, steps: int = 100) -> tuple[float, float, float, float]:
    """Median us per step of each layer of the single env, round-robin from the same
    reset: `gym.make`'s env (wrappers included), the env itself, its task, the physics."""
    env = gym.make("SquishyDrop-v0")
    raw = env.unwrapped
    task = raw.task
    action = env.action_space.sample()
    batch = np.asarray(action, dtype=np.float64)[None]
    layers = (
        lambda: env.step(action),
        lambda: raw.step(action),
        lambda: task.step(batch),
        lambda: task.world.step(task.state, task.control),  # the physics, with its checks
    )
    times: list[list[float]] = [[] for _ in layers]
    for _ in range(repeats + 1):  # the first round warms up
        for k, layer in enumerate(layers):
            env.reset(seed=0)
            start = time.perf_counter()
            for _ in range(steps):
                layer()
            times[k].append((time.perf_counter() - start) / steps * 1e6)
    env.close()
    return tuple(statistics.median(t[1:]) for t in times)


STAGE_SETS = (
    ("integrator alone", ()),
    ("+ gravity", ("gravity",)),
    ("+ springs", ("gravity", "springs")),
    ("+ static contacts", ("gravity", "springs", "static_contacts")),
    ("+ friction", ("gravity", "springs", "static_contacts", "friction")),
    ("+ control (the env's)", ("gravity", "springs", "control", "static_contacts", "friction")),
    ("+ area floor (the default guard)",
     ("gravity", "springs", "control", "area_floor", "static_contacts", "friction")),
)  # fmt: skip


def physics_by_stage(repeats: int, steps: int = 200) -> list[tuple[str, float]]:
    """Median us per step of one world of the env's scene with its effects added one
    at a time, each from the same snapshot (the squishy at rest on the pad)."""
    from squishy_env.physics.world import World
    from squishy_env.task import TaskConfig, task_scene

    scene = task_scene(TaskConfig())
    model, layout = scene.model()
    full = scene.build(1)
    state = full.initial_state()
    for _ in range(400):
        full.step(state)
    snapshot = (state.positions.copy(), state.velocities.copy())
    worlds = [World(model, layout, effects, full.integrator, full.dt, full.substeps)
              for _, effects in STAGE_SETS]  # fmt: skip
    times: list[list[float]] = [[] for _ in worlds]
    for _ in range(repeats + 1):
        for k, world in enumerate(worlds):
            state.positions[:], state.velocities[:] = snapshot
            start = time.perf_counter()
            for _ in range(steps):
                world.step(state)
            times[k].append((time.perf_counter() - start) / steps * 1e6)
    names = [name for name, _ in STAGE_SETS]
    return [(name, statistics.median(t[1:])) for name, t in zip(names, times, strict=True)]


# --- vector envs ------------------------------------------------------------------------


def vector_env_step(envs: gym.vector.VectorEnv) -> Callable[[], None]:
    """A function that steps `envs` once with random actions, after 20 warm-up steps."""
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (64, *envs.action_space.shape)).astype(np.float32)
    counter = [0]

    def step() -> None:
        envs.step(actions[counter[0] % 64])
        counter[0] += 1

    for _ in range(20):
        step()
    return step


def vector_runner(envs: gym.vector.VectorEnv, seconds: float) -> Callable[[], float]:
    """A block runner of `envs` with random actions, in env-steps/s."""
    return block_runner(vector_env_step(envs), envs.num_envs, seconds)


# --- physics vs pymunk -----------------------------------------------------------------


def our_point_substeps(worlds: int, repeats: int, seconds: float) -> float:
    world = load_scene("default").build(worlds)
    state = world.initial_state()
    state.positions[:, :, 0] += np.linspace(-1.5, 1.5, worlds)[:, None]
    for _ in range(360):  # 6 s: the blob at rest on the floor, contacts every substep
        world.step(state)
    n = calibrate(lambda: world.step(state), seconds)

    def block() -> int:
        for _ in range(n):
            world.step(state)
        return n * worlds * world.substeps * world.model.num_points

    return median_rate(block, repeats)


def pymunk_point_substeps(repeats: int, seconds: float) -> float | None:
    """A pymunk softbody with the default blob's masses and springs, one world."""
    try:
        import pymunk
    except ImportError:
        return None
    scene = load_scene("default")
    model, layout = scene.model()
    world = scene.build(1)
    space = pymunk.Space()
    space.gravity = tuple(model.gravity)
    floor = pymunk.Segment(space.static_body, (-1.0, 0.0), (11.0, 0.0), 0.0)
    floor.friction = 0.6
    space.add(floor)
    bodies = []
    for p, (x, y) in enumerate(layout.initial_positions):
        mass = float(model.point_masses[p])
        body = pymunk.Body(mass, pymunk.moment_for_circle(mass, 0, 0.02))
        body.position = (float(x), float(y))
        shape = pymunk.Circle(body, 0.02)
        shape.friction = 0.6
        shape.filter = pymunk.ShapeFilter(group=1)  # the blob's own points do not collide
        space.add(body, shape)
        bodies.append(body)
    for (a, b), rest, k, c in zip(
        model.spring_points,
        model.spring_rest_lengths,
        model.spring_stiffness,
        model.spring_damping,
        strict=True,
    ):
        spring = pymunk.DampedSpring(bodies[a], bodies[b], (0, 0), (0, 0), rest, k, c)
        space.add(spring)
    h = world.substep
    for _ in range(360 * world.substeps):
        space.step(h)

    def substep() -> None:
        space.step(h)

    n = calibrate(substep, seconds)

    def block() -> int:
        for _ in range(n):
            space.step(h)
        return n * len(bodies)

    return median_rate(block, repeats)


# --- PPO time split ------------------------------------------------------------------------


def default_ppo(wrap: Callable | None = None):
    """PPO as the default training run sets it up (configs/ppo_squishydrop.yaml: the
    native vector env, VecMonitor, VecNormalize), the VecEnv passed through `wrap`
    before VecNormalize. Needs stable-baselines3."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.config import load_config
    from agents.train_ppo import make_vec_env, policy_kwargs

    config = load_config("configs/ppo_squishydrop.yaml")
    venv = make_vec_env(config, config.n_envs, config.seed)
    env = VecNormalize(venv if wrap is None else wrap(venv), gamma=config.ppo.gamma)
    return PPO(
        config.policy, env, seed=0, device="cpu", policy_kwargs=policy_kwargs(config),
        **dataclasses.asdict(config.ppo),
    )  # fmt: skip


def ppo_env_share(timesteps: int) -> float | None:
    """Fraction of PPO's wall time spent stepping and resetting the env."""
    try:
        from stable_baselines3.common.vec_env import VecEnvWrapper
    except ImportError:
        return None

    class Timed(VecEnvWrapper):
        def __init__(self, venv) -> None:
            super().__init__(venv)
            self.seconds = 0.0

        def reset(self):
            start = time.perf_counter()
            obs = self.venv.reset()
            self.seconds += time.perf_counter() - start
            return obs

        def step_wait(self):
            start = time.perf_counter()
            result = self.venv.step_wait()
            self.seconds += time.perf_counter() - start
            return result

        def step_async(self, actions) -> None:
            start = time.perf_counter()
            self.venv.step_async(actions)
            self.seconds += time.perf_counter() - start

    timed: Timed | None = None

    def time_the_env(venv) -> Timed:
        nonlocal timed
        timed = Timed(venv)
        return timed

    model = default_ppo(time_the_env)
    start = time.perf_counter()
    model.learn(timesteps)
    total = time.perf_counter() - start
    return timed.seconds / total


# --- start-up and memory --------------------------------------------------------------------

STARTUP = (
    "import time; t = time.perf_counter(); import gymnasium as gym, squishy_env; "
    "env = gym.make('SquishyDrop-v0'); env.reset(seed=0); env.step(env.action_space.sample()); "
    "print(time.perf_counter() - t)"
)


def startup_seconds(cold: bool) -> float:
    environment = dict(os.environ)
    with tempfile.TemporaryDirectory() as cache:
        if cold:
            environment["NUMBA_CACHE_DIR"] = cache
        else:  # fill the cache first
            subprocess.run(
                [sys.executable, "-c", STARTUP], env=environment, check=True, capture_output=True
            )
        times = [
            float(
                subprocess.run(
                    [sys.executable, "-c", STARTUP],
                    env=environment,
                    check=True,
                    capture_output=True,
                    text=True,
                ).stdout
            )
            for _ in range(1 if cold else 3)
        ]
    return statistics.median(times)


def resident_mib() -> float:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def memory_over_steps(world_steps: int, worlds: int = 256) -> tuple[float, float, float]:
    """Resident MiB after warm-up, at the midpoint and at the end of world_steps."""
    envs = gym.make_vec("SquishyDrop-v0", num_envs=worlds)
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    steps = world_steps // worlds
    readings = []
    for k in range(steps):
        envs.step(rng.uniform(-1, 1, (worlds, 2)).astype(np.float32))
        if k in (steps // 10, steps // 2, steps - 1):
            readings.append(resident_mib())
    envs.close()
    return tuple(readings)


def machine() -> str:
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as info:
            model = next(line.split(":", 1)[1].strip() for line in info if "model name" in line)
    except (OSError, StopIteration):
        pass
    import numba

    return (
        f"{model}, {os.cpu_count()} logical CPUs, Python {platform.python_version()}, "
        f"numba {numba.__version__}, numpy {np.__version__}, gymnasium {gym.__version__}"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--block-seconds", type=float, default=0.5)
    parser.add_argument("--ppo-timesteps", type=int, default=65536)
    parser.add_argument("--memory-steps", type=int, default=1_000_000)
    parser.add_argument("--skip-ppo", action="store_true")
    args = parser.parse_args(argv)
    r, s = args.repeats, args.block_seconds
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    rows: list[tuple[str, str, str]] = []

    def fmt(value: float | None, unit: str = "") -> str:
        return "n/a" if value is None else f"{value:,.0f}{unit}"

    print("single envs ...", file=sys.stderr)
    peers = ("SquishyDrop-v0", "LunarLanderContinuous-v3", "Pendulum-v1")
    runners = {env_id: single_env_runner(env_id, s) for env_id in peers}
    present = [env_id for env_id in peers if runners[env_id] is not None]
    rates, ratios = interleaved_rates([runners[env_id] for env_id in present], r)
    rate = dict(zip(present, rates, strict=True))
    ratio = dict(zip(present, ratios, strict=True))
    versus = (
        f"{ratio['LunarLanderContinuous-v3']:.2f}x LunarLander"
        if "LunarLanderContinuous-v3" in ratio
        else "LunarLander n/a"
    )
    rows += [
        ("single env, `gym.make`", "SquishyDrop-v0 steps/s",
         f"{fmt(rate['SquishyDrop-v0'])} ({versus}, median of per-round ratios)"),
        ("", "LunarLanderContinuous-v3 steps/s", fmt(rate.get("LunarLanderContinuous-v3"))),
        ("", "Pendulum-v1 steps/s", fmt(rate.get("Pendulum-v1"))),
    ]  # fmt: skip
    made, env_only, task_only, physics_only = single_env_split(r)
    rows.append(
        ("single env, where a step goes", "us per step: gym.make / env / task / physics",
         f"{made:.1f} / {env_only:.1f} / {task_only:.1f} / {physics_only:.1f} "
         f"(physics {100 * physics_only / made:.0f}%)")
    )  # fmt: skip
    stages = physics_by_stage(r)
    rows.append(
        ("physics, 1 world, by stage", "us per step, effects added one at a time: "
         + " / ".join(name for name, _ in stages),
         " / ".join(f"{t:.1f}" for _, t in stages))
    )  # fmt: skip
    print("vector envs ...", file=sys.stderr)
    for n in (1, 16, 64, 256):
        native = gym.make_vec("SquishyDrop-v0", num_envs=n)
        sync = gym.vector.SyncVectorEnv([lambda: gym.make("SquishyDrop-v0")] * n)
        (native_rate, sync_rate), (_, over_sync) = interleaved_rates(
            [vector_runner(native, s), vector_runner(sync, s)], r
        )
        native.close()
        sync.close()
        rows.append(
            (f"vector env, {n} worlds", "native / SyncVectorEnv env-steps/s",
             f"{fmt(native_rate)} / {fmt(sync_rate)} ({over_sync:.1f}x)")
        )  # fmt: skip
    print("physics ...", file=sys.stderr)
    physics = our_point_substeps(256, r, s)
    physics_one = our_point_substeps(1, r, s)
    pymunk_rate = pymunk_point_substeps(r, s)
    vs = f" ({physics / pymunk_rate:.0f}x pymunk)" if pymunk_rate else ""
    rows += [
        ("physics, 256 worlds", "point-substeps/s", fmt(physics) + vs),
        ("physics, 1 world", "point-substeps/s", fmt(physics_one)),
        ("pymunk softbody, same size", "point-substeps/s", fmt(pymunk_rate)),
    ]
    if not args.skip_ppo:
        print("PPO split ...", file=sys.stderr)
        share = ppo_env_share(args.ppo_timesteps)
        rows.append(("PPO (default config)", "share of wall time in the env",
                     "n/a" if share is None else f"{100 * share:.1f}%"))  # fmt: skip
    print("start-up ...", file=sys.stderr)
    rows += [
        ("start-up, numba cache warm", "import to first step", f"{startup_seconds(False):.2f} s"),
        ("start-up, cold (compiling)", "import to first step", f"{startup_seconds(True):.2f} s"),
    ]
    print("memory ...", file=sys.stderr)
    early, middle, end = memory_over_steps(args.memory_steps)
    rows.append(
        (f"memory, {args.memory_steps:,} world-steps", "resident MiB at 10% / 50% / 100%",
         f"{early:.1f} / {middle:.1f} / {end:.1f}")
    )  # fmt: skip
    print("| measure | unit | value |\n|---|---|---|")
    for row in rows:
        print(f"| {' | '.join(row)} |")
    print(f"\nMachine: {machine()}; load average before the run {os.getloadavg()[0]:.2f}.")
    command = " ".join(["python benchmarks/env_throughput.py", *sys.argv[1:]])
    print(f"Command: `{command}`")


if __name__ == "__main__":
    main()
