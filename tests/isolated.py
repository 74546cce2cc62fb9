"""Run Python in a fresh interpreter, so that a crash fails one test instead of taking
pytest down with it (the probes of docs/reliability.md: a segfault at the boundary into
compiled code must be a failed test, not a dead test run)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_python(code: str, *args: str, timeout: float = 300.0, cwd: Path | None = None,
               **env: str) -> subprocess.CompletedProcess[str]:  # fmt: skip
    """Run `code` (dedented) with `args` in a new interpreter of this Python, with the
    checkout's root first on the path and headless SDL; fail if a signal ended it
    (returncode < 0: a segfault is -11)."""
    environment = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
        "SDL_VIDEODRIVER": "dummy",
        "SDL_AUDIODRIVER": "dummy",
        **env,
    }
    result = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code), *args],
        capture_output=True, text=True, timeout=timeout, cwd=cwd or ROOT, env=environment,
    )  # fmt: skip
    assert result.returncode >= 0, (
        f"the interpreter was killed by signal {-result.returncode}\n"
        f"stdout:\n{result.stdout[-3000:]}\nstderr:\n{result.stderr[-3000:]}"
    )
    return result


def raises_in_subprocess(code: str, error: type[BaseException], *fragments: str) -> None:
    """Assert that `code`, run by `run_python`, ends with an uncaught `error` whose
    message holds every one of `fragments` (and not with a crash or another error)."""
    result = run_python(code)
    assert result.returncode == 1, (
        f"expected {error.__name__}, got exit {result.returncode}:\n{result.stderr[-3000:]}"
    )
    last = result.stderr.strip().splitlines()[-1] if result.stderr.strip() else ""
    assert last.startswith(f"{error.__name__}:") or f".{error.__name__}:" in last, result.stderr[
        -3000:
    ]
    for fragment in fragments:
        assert fragment in last, f"{fragment!r} not in the error {last!r}"
