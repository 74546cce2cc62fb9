"""A training run's checkpoints, each one unit: the model and its normalisation
statistics are there together, checked, or not at all.

    RUN/checkpoints/checkpoint_N_steps/
        model.zip          the PPO model after N env steps
        vecnormalize.pkl   its VecNormalize statistics (runs with normalize: true)
        manifest.json      the size and sha256 of each file above, written last

`save_checkpoint` writes the files into a hidden `.partial_...` directory beside the
checkpoints, flushes each to disk, writes the manifest, and renames the directory into
place in one step (then flushes that rename): a kill at any instant leaves the whole new
checkpoint or none of it, and the earlier ones as they were.

`resumable_checkpoint` picks the latest checkpoint. It removes the leftovers of killed
writes (hidden `.partial_*` and `.stale_*` entries) and refuses, with a ValueError naming
it and the previous complete checkpoint, a latest one whose files no longer match its
manifest (damaged after it was written, e.g. truncated by hand); `damaged_checkpoint`
words the same refusal for one that fails to load. To resume from the previous one,
delete the damaged directory: then it is the latest. (Resuming from an older
checkpoint while a newer one stays would let a later --resume pick the newer one, from
the abandoned continuation.)

Runs written before this layout kept pairs `model_N_steps.zip` + `vecnormalize_N_steps.pkl`
in `checkpoints/`. Such a pair is still read as a checkpoint when both files are there (a
model without its statistics is the remains of a killed write, and is ignored); it has
no manifest, so only loading it can find it damaged.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from agents.files import PARTIAL, fsync_path

MODEL = "model.zip"
STATS = "vecnormalize.pkl"
MANIFEST = "manifest.json"
STALE = ".stale_"
"""Prefix of a replaced checkpoint set aside while its successor is renamed in."""
CHECKPOINT_PATTERN = re.compile(r"checkpoint_(\d+)_steps$")
LEGACY_MODEL_PATTERN = re.compile(r"model_(\d+)_steps\.zip$")

Writer = Callable[[Path], object]
"""Writes one file at the path it is given."""


@dataclass(frozen=True)
class Checkpoint:
    """One checkpoint: the model and statistics after `steps` env steps."""

    steps: int
    path: Path
    """Its directory (for a pair of the old layout: the model file)."""
    model: Path
    stats: Path | None
    """The VecNormalize statistics; None in a run without normalisation."""
    manifest: Path | None
    """None for a pair of the old layout."""


def checkpoint_name(steps: int) -> str:
    return f"checkpoint_{steps}_steps"


def save_checkpoint(
    directory: Path, steps: int, write_model: Writer, write_stats: Writer | None
) -> Path:
    """Write the checkpoint after `steps` env steps into `directory` as one unit (see
    the module docstring) and return its path; one of the same steps is replaced."""
    directory.mkdir(parents=True, exist_ok=True)
    final = directory / checkpoint_name(steps)
    partial = directory / f".partial_{final.name}_{uuid.uuid4().hex[:8]}"
    partial.mkdir()
    writers = {MODEL: write_model, **({STATS: write_stats} if write_stats else {})}
    files = {}
    for name, write in writers.items():
        write(partial / name)
        fsync_path(partial / name)
        files[name] = describe(partial / name)
    (partial / MANIFEST).write_text(json.dumps({"timesteps": steps, "files": files}, indent=2))
    fsync_path(partial / MANIFEST)
    fsync_path(partial)
    stale = None
    if final.exists():
        stale = directory / f"{STALE}{final.name}"
        shutil.rmtree(stale, ignore_errors=True)
        os.rename(final, stale)
    os.rename(partial, final)
    fsync_path(directory)
    if stale is not None:
        shutil.rmtree(stale)
    return final


def describe(path: Path) -> dict[str, object]:
    """What a manifest records of a file: its size in bytes and sha256."""
    return {"bytes": path.stat().st_size, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


def find_checkpoints(directory: Path, normalized: bool) -> list[Checkpoint]:
    """The checkpoints in `directory`, fewest steps first, both layouts (the new one
    wins a tie); a pair of the old layout counts only with the statistics a run with
    normalisation needs."""
    found: dict[int, Checkpoint] = {}
    if not directory.is_dir():
        return []
    for path in directory.iterdir():
        if match := LEGACY_MODEL_PATTERN.fullmatch(path.name):
            steps = int(match.group(1))
            stats = directory / f"vecnormalize_{steps}_steps.pkl"
            if normalized and not stats.is_file():
                continue  # the remains of a killed write: a model without its statistics
            found[steps] = Checkpoint(steps, path, path, stats if normalized else None, None)
    for path in directory.iterdir():
        if (match := CHECKPOINT_PATTERN.fullmatch(path.name)) and path.is_dir():
            steps = int(match.group(1))
            stats = path / STATS if normalized else None
            found[steps] = Checkpoint(steps, path, path / MODEL, stats, path / MANIFEST)
    return [found[steps] for steps in sorted(found)]


def damage(checkpoint: Checkpoint) -> str | None:
    """What is wrong with `checkpoint` by its manifest, or None if nothing is (a pair of
    the old layout, having none, is taken as it is)."""
    if checkpoint.manifest is None:
        return None
    try:
        manifest = json.loads(checkpoint.manifest.read_text())
        steps, files = manifest["timesteps"], dict(manifest["files"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        return f"its {MANIFEST} cannot be read ({type(error).__name__}: {error})"
    if steps != checkpoint.steps:
        return f"its {MANIFEST} is for {steps} steps"
    if checkpoint.stats is not None and STATS not in files:
        return f"it holds no {STATS}, and the run normalises its observations"
    for name, expected in files.items():
        path = checkpoint.path / name
        if not path.is_file():
            return f"{name} is missing"
        if describe(path) != expected:
            return (
                f"{name} does not match its manifest ({path.stat().st_size} bytes, "
                f"the manifest says {expected.get('bytes')})"
            )
    return None


def remove_leftovers(directory: Path) -> None:
    """Remove what killed writes left in `directory`: hidden partial and stale entries."""
    if not directory.is_dir():
        return
    for path in directory.iterdir():
        if path.name.startswith(STALE) or (path.name.startswith(".") and PARTIAL in path.name):
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink()


def resumable_checkpoint(directory: Path, normalized: bool) -> Checkpoint | None:
    """The latest checkpoint in `directory` after removing leftovers; None if there is
    none; ValueError (`damaged_checkpoint`) if it fails its manifest."""
    remove_leftovers(directory)
    found = find_checkpoints(directory, normalized)
    if not found:
        return None
    latest = found[-1]
    problem = damage(latest)
    if problem is not None:
        raise damaged_checkpoint(latest, problem, found[:-1])
    return latest


def damaged_checkpoint(
    checkpoint: Checkpoint, problem: str, earlier: list[Checkpoint]
) -> ValueError:
    """The refusal of a damaged `checkpoint`: what is wrong, the previous complete one
    among `earlier` (fewest steps first), and how to resume from it."""
    previous = next((c for c in reversed(earlier) if damage(c) is None), None)
    remedy = (
        f"the previous complete one is {previous.path.name} ({previous.steps} steps): delete "
        f"the damaged one and --resume again to continue from it"
        if previous is not None
        else "there is no complete checkpoint before it: delete it and train the run anew"
    )
    return ValueError(f"checkpoint {checkpoint.path} is damaged: {problem}; {remedy}")
