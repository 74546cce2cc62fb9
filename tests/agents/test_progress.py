"""What train_ppo prints while it runs: plain progress lines when stdout is not a
terminal (a pipe here), and the notice before the simulator's first compile."""

from __future__ import annotations

import io
import re
import subprocess
import sys
import threading
from pathlib import Path

from agents.progress import COMPILE_NOTICE, ProgressLines
from tests.agents.conftest import ROOT, TINY, environment, write_config
from tests.isolated import run_python

LINE = re.compile(
    r"progress: ([\d,]+) / ([\d,]+) steps \((\d+)%\), ([\d,]+) steps/s, "
    r"last evaluation: (none yet|success rate (\d\.\d\d))$"
)


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_lines_come_at_most_every_interval_with_the_rate_since_the_last():
    out, clock = io.StringIO(), Clock()
    lines = ProgressLines(1000, "last evaluation", interval=10.0, stream=out, clock=clock)
    for t, steps, success in [(0, 4, None), (9.9, 100, None), (10, 104, None), (15, 200, 0.5),
                              (19.9, 300, 0.5), (20.5, 401, 0.25)]:  # fmt: skip
        clock.now = t
        lines.update(steps, success)
    assert out.getvalue().splitlines() == [
        "progress: 104 / 1,000 steps (10%), 10 steps/s, last evaluation: none yet",
        "progress: 401 / 1,000 steps (40%), 28 steps/s, last evaluation: success rate 0.25",
    ]


def test_train_ppo_prints_progress_lines_to_a_pipe(smoke_run: Path, tmp_path: Path):
    """With the interval shortened (a tiny run takes seconds, not minutes), a run whose
    stdout is a pipe prints progress lines, and no compile notice: the smoke run has
    filled numba's cache."""
    config = write_config(tmp_path / "tiny.yaml", **{**TINY, "video_episodes": 0})
    result = run_python(
        """
        import sys
        import agents.progress
        from agents.train_ppo import main

        agents.progress.PROGRESS_INTERVAL = 0.2
        sys.exit(main(sys.argv[1:]))
        """,
        "--config", str(config), "--total-timesteps", "2048", "--n-envs", "4",
        "--run-dir", str(tmp_path / "run"),
        OMP_NUM_THREADS="1",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    progress = [
        LINE.match(line) for line in result.stdout.splitlines() if line.startswith("progress")
    ]
    assert progress and all(progress), result.stdout
    steps = [int(m.group(1).replace(",", "")) for m in progress]
    assert steps == sorted(steps) and 0 < steps[-1] <= 2048
    assert all(m.group(2) == "2,048" for m in progress)
    # The smoke config evaluates at 1024 steps: the lines after it report its success rate.
    assert [m.group(6) is not None for m in progress] == [s >= 1024 for s in steps]
    assert COMPILE_NOTICE not in result.stdout
    assert "\r" not in result.stdout + result.stderr  # no progress bar redraws in the log


def test_a_cold_cache_gets_the_compile_notice_first(tmp_path: Path):
    """With an empty numba cache the first line says the simulator is compiling; the
    run is stopped there (the compile itself takes a minute)."""
    config = write_config(tmp_path / "tiny.yaml", **TINY)
    process = subprocess.Popen(
        [sys.executable, "-m", "agents.train_ppo", "--config", str(config),
         "--run-dir", str(tmp_path / "run")],
        cwd=ROOT, env={**environment(), "NUMBA_CACHE_DIR": str(tmp_path / "cache")},
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    watchdog = threading.Timer(300, process.kill)
    watchdog.start()
    try:
        first = process.stdout.readline().rstrip("\n")
    finally:
        process.kill()
        process.wait()
        watchdog.cancel()
    assert first == COMPILE_NOTICE
