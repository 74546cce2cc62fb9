"""Shared set-up of the agents' tests: the command-line runner, its error-line check,
and one tiny training run that several test modules read (a few seconds to make)."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
ENV_ID = "SquishyDrop-v0"
TINY = {
    "n_steps": 256,
    "batch_size": 256,
    "n_epochs": 2,
    "eval_freq": 1024,
    "eval_episodes": 4,
    "checkpoint_freq": 1024,
    "video_episodes": 1,
    "max_episode_steps": 100,
}
TOTAL, N_ENVS = 2048, 4


def environment() -> dict[str, str]:
    """The environment of a tool run by a test: headless, and torch on one thread (the
    tiny networks are faster so; on a shared 2-core machine two threads waiting on each
    other made each small matrix product take milliseconds)."""
    return {**os.environ, "SDL_VIDEODRIVER": "dummy", "OMP_NUM_THREADS": "1"}


def run_module(module: str, *args: str | Path) -> subprocess.CompletedProcess[str]:
    """`python -m module args...` from the repository root, headless."""
    return subprocess.run(
        [sys.executable, "-m", module, *map(str, args)],
        cwd=ROOT,
        env=environment(),
        capture_output=True,
        text=True,
        timeout=600,
    )


def assert_one_error_line(stderr: str, *fragments: str) -> None:
    """`stderr` is a single `error: ...` line holding every one of `fragments`."""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr[-3000:]
    assert lines[0].startswith("error: "), stderr[-3000:]
    for fragment in fragments:
        assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"


def assert_exit_2_with_one_line(result: subprocess.CompletedProcess[str], *fragments: str) -> None:
    assert result.returncode == 2, result.stderr[-3000:]
    assert_one_error_line(result.stderr, *fragments)


def run_main(
    capsys: pytest.CaptureFixture[str], main: Callable[[list[str]], int], *args: str | Path
) -> tuple[int, str, str]:
    """A tool's main(argv) in this process: its exit status, stdout and stderr."""
    try:
        status = main([str(arg) for arg in args])
    except SystemExit as exit_:  # argparse's usage errors
        status = exit_.code
    out, err = capsys.readouterr()
    return status, out, err


def write_config(path: Path, **keys: Any) -> Path:
    """A one-entry config file {ENV_ID: keys} at `path`."""
    path.write_text(yaml.safe_dump({ENV_ID: keys}))
    return path


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2048-step run of 4 worlds with a tiny config (a few seconds). Read it, do not
    change it: copy it first."""
    base = tmp_path_factory.mktemp("smoke")
    config = write_config(base / "tiny.yaml", **TINY)
    run_dir = base / "run"
    result = run_module(
        "agents.train_ppo",
        "--config", config,
        "--total-timesteps", TOTAL,
        "--n-envs", N_ENVS,
        "--run-dir", run_dir,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert f"run saved in {run_dir}" in result.stdout
    return run_dir
