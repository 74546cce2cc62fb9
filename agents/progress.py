"""What the training tools print while they run, for a reader at a terminal or of a log:
a notice before the simulator's first compile, and plain progress lines.

Under `nohup`, in CI or piped to a file, a progress bar draws nothing (or a line per
redraw), so the tools print a plain line at most every `PROGRESS_INTERVAL` seconds.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

COMPILE_NOTICE = "compiling the simulator (first run, about 3 minutes on 2 cores)..."
PROGRESS_INTERVAL = 10.0
"""Seconds, at least, between two progress lines."""


def simulator_needs_compiling() -> bool:
    """Whether numba's on-disk cache lacks the env's compiled kernels (a fresh clone,
    another Python or numba version, a changed task module): the first env step then
    compiles them, which takes about 3 minutes on 2 cores (`benchmarks/env_throughput.py`,
    start-up cold)."""
    from squishy_env import task

    kernels = (
        task.start_episodes,
        task.step_worlds,
        task.step_worlds_in_parallel,
        task.write_observations,
    )
    try:
        # numba's own check, without compiling: an index that is missing, of another
        # numba version or older than its source file loads as empty.
        return any(not kernel._cache._cache_file._load_index() for kernel in kernels)
    except AttributeError:  # NUMBA_DISABLE_JIT, or numba's cache internals changed
        return False


def announce_compile(stream: TextIO | None = None) -> None:
    """Print `COMPILE_NOTICE` (flushed) if the simulator will compile before it runs."""
    if simulator_needs_compiling():
        print(COMPILE_NOTICE, file=stream or sys.stdout, flush=True)


class ProgressLines:
    """Plain progress lines: `progress: T / TOTAL steps (P%), R steps/s, <last>`, where R
    is the rate since the previous line and <last> the latest success rate, at most
    one line per `interval` seconds.

    Args:
        total: steps the run trains for.
        success_label: what the success rate is of, e.g. "last evaluation".
        interval: seconds, at least, between lines (None: `PROGRESS_INTERVAL`).
        stream: where to print (stdout when None).
        clock: seconds, monotonic.
    """

    def __init__(
        self,
        total: int,
        success_label: str,
        interval: float | None = None,
        stream: TextIO | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total = total
        self.success_label = success_label
        self.interval = PROGRESS_INTERVAL if interval is None else interval
        self.stream = stream
        self.clock = clock
        self._last_time: float | None = None
        self._last_steps = 0

    def update(self, steps: int, success_rate: float | None) -> None:
        """Print a line if `interval` seconds have passed since the last one. The first
        call only starts the clock: it comes after the first step, so neither a compile
        nor a resumed run's earlier steps count in the first rate."""
        now = self.clock()
        if self._last_time is None:
            self._last_time, self._last_steps = now, steps
            return
        elapsed = now - self._last_time
        if elapsed < self.interval:
            return
        rate = (steps - self._last_steps) / elapsed
        success = "none yet" if success_rate is None else f"success rate {success_rate:.2f}"
        print(
            f"progress: {steps:,} / {self.total:,} steps ({100 * steps / self.total:.0f}%), "
            f"{rate:,.0f} steps/s, {self.success_label}: {success}",
            file=self.stream or sys.stdout,
            flush=True,
        )
        self._last_time, self._last_steps = now, steps
