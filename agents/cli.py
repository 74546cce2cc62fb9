"""What the command-line tools share: a user error is one `error: ...` line on stderr
and exit status 2, never a traceback, whether argparse or the tool itself found it."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

USER_ERROR = 2
"""Exit status of a refused command line or input (argparse's own)."""


class Parser(argparse.ArgumentParser):
    """argparse whose usage errors are one `error: ...` line (argparse prints the
    usage first, a second line that a script reading stderr would have to skip)."""

    def error(self, message: str) -> NoReturn:
        self.exit(USER_ERROR, f"error: {message}\n")


def tool_parser(prog: str, doc: str) -> Parser:
    """A Parser whose help is a tool's module docstring `doc`: its first paragraph the
    description, everything after the usage paragraph the epilog."""
    summary, _, details = doc.partition("\n\n")
    return Parser(
        prog=prog,
        description=summary,
        epilog=details.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def finish_run(run: Callable[[], tuple[dict[str, Any], str | Path]]) -> int:
    """Do a training tool's `run` (which returns its metrics and where it saved the
    run) and print both; a user error (ValueError) is one error line and exit status 2,
    Ctrl-C exit status 130 (the tool has saved what it could)."""
    try:
        metrics, saved = run()
    except ValueError as error:
        return report_error(error)
    except KeyboardInterrupt:
        return 130
    print(json.dumps(metrics, indent=2))
    print(f"run saved in {saved}")
    return 0


def report_error(error: Exception) -> int:
    """Print `error` as one `error: ...` line on stderr; the exit status to return."""
    print(f"error: {' '.join(str(error).splitlines())}", file=sys.stderr)
    return USER_ERROR


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _int_at_least(text, 0)


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _int_at_least(text, 1)


def _int_at_least(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
    return value


def json_mapping(text: str) -> dict[str, Any]:
    """argparse type: a JSON object, as a dict."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not valid JSON ({error}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(
            f"must be a JSON mapping like '{{\"num_pegs\": 2}}', got {text!r}"
        )
    return value
