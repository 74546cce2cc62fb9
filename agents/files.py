"""Writes that a kill (or a power cut) cannot leave half done: a file or directory is
written under a temporary name, flushed to disk, and renamed into place, and the
rename itself is flushed by syncing the directory that holds it."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

PARTIAL = ".partial"
"""Marks the temporary name of a file being written (`.NAME.partial.SUFFIX`)."""


def fsync_path(path: Path) -> None:
    """Flush a file's or directory's contents to disk."""
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def partial_name(path: Path) -> Path:
    """The temporary name `path` is written under: hidden, its suffix kept (SB3 appends
    .zip to a model path that lacks it)."""
    return path.with_name(f".{path.stem}{PARTIAL}{path.suffix}")


def write_file(path: Path, write: Callable[[Path], object]) -> None:
    """Call write(temporary path), then make that file `path`, durably and atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = partial_name(path)
    write(partial)
    fsync_path(partial)
    os.replace(partial, path)
    fsync_path(path.parent)


def write_text(path: Path, text: str) -> None:
    """`path` holds `text`, written durably and atomically."""
    write_file(path, lambda partial: partial.write_text(text))


def remove_file(path: Path) -> None:
    """Remove `path` if it exists, durably (the directory entry is flushed)."""
    if path.exists():
        path.unlink()
        fsync_path(path.parent)
