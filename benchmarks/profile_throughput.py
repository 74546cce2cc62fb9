"""Where the env's time goes: a sampling profile (py-spy) of each throughput workload.

    python benchmarks/profile_throughput.py [--seconds 8] [--rate 499]

Runs each workload of `env_throughput.py`'s goals in its own process under
`py-spy record` and prints, per workload, the share of samples by where the main
thread was (the innermost Python frame): the compiled task step (numba: control,
physics, reward and observations for every world in one call; py-spy sees no frames
inside it), the rest of squishy_env and agents (Python), gymnasium, stable-baselines3,
torch, numpy, and the workload's own loop; then its top lines. Only samples taken
inside the timed loop count (imports, compilation and warm-up are left out).

Workloads: the single env through `gym.make` (goal 1), `SyncVectorEnv` over 64 single
envs and the native vector env at 64 and 256 worlds (goal 2), and the default PPO
config for `--ppo-timesteps` (goal 4), where the share of samples inside the SB3
adapter is the env's share of training. py-spy is an optional install
(`pip install py-spy`); without it the script says so and exits with status 2.
"""

from __future__ import annotations

import argparse
import ast
import collections
import inspect
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable
from importlib import metadata

LOOP = "profiled_loop"
"""The function every workload's timed work runs under: samples outside it are dropped."""

WORKLOADS = ("single", "sync64", "native64", "native256", "ppo")


# --- the workloads, run in the child process ---------------------------------------------


def profiled_loop(work: Callable[[], None]) -> None:
    """Run the timed work: the frame that marks the samples that count."""
    work()


def repeat_for(step: Callable[[], None], seconds: float) -> None:
    """Call `step` for about `seconds`."""
    stop = time.perf_counter() + seconds
    while time.perf_counter() < stop:
        for _ in range(100):
            step()


def run_workload(name: str, seconds: float, ppo_timesteps: int) -> None:
    import gymnasium as gym
    from env_throughput import default_ppo, single_env_step, vector_env_step

    import squishy_env  # noqa: F401  (registers SquishyDrop-v0)

    if name == "ppo":
        model = default_ppo()
        warm_up = model.n_steps * model.n_envs  # one rollout and update
        model.learn(warm_up)
        profiled_loop(lambda: model.learn(ppo_timesteps, reset_num_timesteps=False))
        return
    if name == "single":
        step = single_env_step("SquishyDrop-v0")
    else:
        worlds = int(name.removeprefix("sync").removeprefix("native"))
        if name.startswith("sync"):
            envs = gym.vector.SyncVectorEnv([lambda: gym.make("SquishyDrop-v0")] * worlds)
        else:
            envs = gym.make_vec("SquishyDrop-v0", num_envs=worlds)
        step = vector_env_step(envs)
    profiled_loop(lambda: repeat_for(step, seconds))


# --- reading py-spy's samples ------------------------------------------------------------


def compiled_call_lines() -> range:
    """Line numbers of the compiled call in `DropTask.step` (task.py): where the main
    thread's innermost Python frame is while numba runs the task step."""
    from squishy_env.task import DropTask

    lines, first = inspect.getsourcelines(DropTask.step)
    tree = ast.parse(textwrap.dedent("".join(lines)))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "_step_worlds":
            return range(first + node.lineno - 1, first + node.end_lineno)
    raise RuntimeError("DropTask.step no longer calls self._step_worlds")


def parse_frame(frame: str) -> tuple[str, str, int]:
    """'function (path/file.py:line)' -> (function, path, line)."""
    function, _, where = frame.rpartition(" (")
    path, _, line = where.rstrip(")").rpartition(":")
    return function, path, int(line) if line.isdigit() else 0


CATEGORIES = (
    "compiled task step (numba)",
    "squishy_env / agents Python",
    "gymnasium",
    "stable_baselines3",
    "torch",
    "numpy",
    "workload loop / other",
)


def category(function: str, path: str, line: int, compiled: range) -> str:
    path = path.replace(os.sep, "/")
    in_task_step = path.endswith("squishy_env/task.py") and function.endswith("step")
    if in_task_step and line in compiled:
        return CATEGORIES[0]
    for key, name in (
        ("squishy_env/", CATEGORIES[1]),
        ("agents/", CATEGORIES[1]),
        ("gymnasium/", CATEGORIES[2]),
        ("stable_baselines3/", CATEGORIES[3]),
        ("torch/", CATEGORIES[4]),
        ("numpy/", CATEGORIES[5]),
    ):
        if key in path:
            return name
    return CATEGORIES[6]


def summarise(raw: str, compiled: range) -> dict:
    """Shares of the samples taken inside LOOP, by category of the innermost frame, the
    top innermost lines, and the share with a frame in the SB3 adapter on the stack."""
    by_category: collections.Counter[str] = collections.Counter()
    by_line: collections.Counter[str] = collections.Counter()
    in_adapter = total = 0
    for row in raw.splitlines():
        stack, _, count = row.rpartition(" ")
        frames = [parse_frame(f) for f in stack.split(";")]
        names = [f[0] for f in frames]
        if LOOP not in names:
            continue
        n = int(count)
        total += n
        function, path, line = frames[-1]
        by_category[category(function, path, line, compiled)] += n
        short = "/".join(path.replace(os.sep, "/").split("/")[-2:])
        by_line[f"{function} ({short}:{line})"] += n
        if any(p.replace(os.sep, "/").endswith("agents/sb3_vec_env.py") for _, p, _ in frames):
            in_adapter += n
    return {"total": total, "categories": by_category, "lines": by_line, "adapter": in_adapter}


def profile(name: str, args: argparse.Namespace, py_spy: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "samples.txt")
        command = [
            py_spy, "record", "--idle", "--nonblocking", "--format", "raw",
            "--rate", str(args.rate), "--output", out,
            "--", sys.executable, os.path.abspath(__file__), "--workload", name,
            "--seconds", str(args.seconds), "--ppo-timesteps", str(args.ppo_timesteps),
        ]  # fmt: skip
        subprocess.run(command, check=True, capture_output=True)
        with open(out) as samples:
            return summarise(samples.read(), compiled_call_lines())


def report(name: str, result: dict, top: int) -> list[str]:
    total = result["total"]
    lines = [f"### {name} ({total:,} samples)", "", "| where | share |", "|---|---:|"]
    for cat in CATEGORIES:
        if result["categories"][cat]:
            lines.append(f"| {cat} | {result['categories'][cat] / total:.1%} |")
    if name == "ppo":
        lines.append(
            f"| (inside the SB3 adapter: the env's share) | {result['adapter'] / total:.1%} |"
        )
    lines += ["", "| innermost line | share |", "|---|---:|"]
    for where, n in result["lines"].most_common(top):
        lines.append(f"| `{where}` | {n / total:.1%} |")
    return [*lines, ""]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=8.0, help="timed seconds per workload")
    parser.add_argument("--rate", type=int, default=499, help="py-spy samples per second")
    parser.add_argument("--ppo-timesteps", type=int, default=65536)
    parser.add_argument("--top", type=int, default=8, help="innermost lines listed per workload")
    parser.add_argument("--only", nargs="+", choices=WORKLOADS, default=WORKLOADS)
    parser.add_argument("--workload", choices=WORKLOADS, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    if args.workload:  # the child process
        sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        run_workload(args.workload, args.seconds, args.ppo_timesteps)
        return
    py_spy = shutil.which("py-spy")
    if py_spy is None:
        print("py-spy is not installed: pip install py-spy", file=sys.stderr)
        sys.exit(2)
    from accuracy_cost import code_state, load_average
    from env_throughput import machine

    version = subprocess.run([py_spy, "--version"], capture_output=True, text=True).stdout
    command = " ".join(["python benchmarks/profile_throughput.py", *(argv or sys.argv[1:])])
    print(f"- Command: `{command}`")
    libraries = ", ".join(
        f"{name} {metadata.version(name)}" for name in ("torch", "stable-baselines3")
    )
    print(f"- Machine: {machine()}, {libraries}; {version.strip()}, {args.rate} samples/s")
    print(f"- Date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; code: {code_state()}")
    print(f"- Load average at the start: {load_average()}")
    print()
    for name in args.only:
        print(f"{name} ...", file=sys.stderr)
        print("\n".join(report(name, profile(name, args, py_spy), args.top)))


if __name__ == "__main__":
    main()
