"""Checkpoints as one unit (agents.checkpoints) and `train_ppo --resume`: a kill at any
instant leaves the previous complete checkpoint usable, a resume says which one it
took, and a checkpoint damaged after it was written is refused by name, with the
previous complete one.

The layout is tested in-process with stand-in writers (an exception in a writer leaves
on disk what a kill at that instant would); the training runs are killed for real, with
SIGKILL, in subprocesses."""

from __future__ import annotations

import hashlib
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from agents.checkpoints import (
    damage,
    find_checkpoints,
    remove_leftovers,
    resumable_checkpoint,
    save_checkpoint,
)
from tests.agents.conftest import (
    ROOT,
    assert_exit_2_with_one_line,
    assert_one_error_line,
    environment,
    run_module,
    write_config,
)

# A checkpoint every rollout (16 steps x 2 worlds), no evaluations during training: most
# of a session's time after start-up goes into checkpoints, so random kills hit them.
KILLABLE = {
    "n_envs": 2,
    "n_steps": 16,
    "batch_size": 32,
    "n_epochs": 1,
    "checkpoint_freq": 32,
    "eval_freq": 10**6,
    "eval_episodes": 2,
    "max_episode_steps": 50,
    "video_episodes": 0,
}
ROLLOUT = 32
DECISION_TIMEOUT = 300.0
RESUMING = re.compile(r"^resuming from (\S+) at (\d+) steps$", re.MULTILINE)
NO_CHECKPOINT_YET = ("no complete checkpoint", "config.yaml does not exist")


def writer(content: bytes) -> Callable[[Path], None]:
    return lambda path: path.write_bytes(content)


def failing_writer(path: Path) -> None:
    path.write_bytes(b"half a fil")
    raise RuntimeError("killed here")


def checkpoints_of(directory: Path, normalized: bool = True) -> list[int]:
    return [c.steps for c in find_checkpoints(directory, normalized)]


# --- the layout -------------------------------------------------------------------------


def test_a_checkpoint_is_one_directory_with_a_manifest_of_its_files(tmp_path: Path) -> None:
    path = save_checkpoint(tmp_path, 64, writer(b"model"), writer(b"stats"))
    assert path == tmp_path / "checkpoint_64_steps"
    assert os.listdir(tmp_path) == ["checkpoint_64_steps"]
    assert sorted(os.listdir(path)) == ["manifest.json", "model.zip", "vecnormalize.pkl"]
    manifest = json.loads((path / "manifest.json").read_text())
    assert manifest == {
        "timesteps": 64,
        "files": {
            "model.zip": {"bytes": 5, "sha256": hashlib.sha256(b"model").hexdigest()},
            "vecnormalize.pkl": {"bytes": 5, "sha256": hashlib.sha256(b"stats").hexdigest()},
        },
    }
    (checkpoint,) = find_checkpoints(tmp_path, normalized=True)
    assert (checkpoint.steps, checkpoint.model, checkpoint.stats) == (
        64, path / "model.zip", path / "vecnormalize.pkl",
    )  # fmt: skip
    assert damage(checkpoint) is None


def test_a_run_without_normalisation_has_no_statistics(tmp_path: Path) -> None:
    path = save_checkpoint(tmp_path, 32, writer(b"model"), None)
    assert sorted(os.listdir(path)) == ["manifest.json", "model.zip"]
    (checkpoint,) = find_checkpoints(tmp_path, normalized=False)
    assert checkpoint.stats is None
    assert damage(checkpoint) is None
    # The same checkpoint is not enough for a run that normalises.
    assert "holds no vecnormalize.pkl" in damage(find_checkpoints(tmp_path, normalized=True)[0])


@pytest.mark.parametrize("failing", ["model", "stats"])
def test_an_interrupted_write_leaves_the_previous_checkpoint_latest(
    tmp_path: Path, failing: str
) -> None:
    save_checkpoint(tmp_path, 32, writer(b"model 32"), writer(b"stats 32"))
    writers = {"model": writer(b"model 64"), "stats": writer(b"stats 64"), failing: failing_writer}
    with pytest.raises(RuntimeError, match="killed here"):
        save_checkpoint(tmp_path, 64, writers["model"], writers["stats"])
    assert checkpoints_of(tmp_path) == [32]
    assert any(name.startswith(".partial_") for name in os.listdir(tmp_path))
    latest = resumable_checkpoint(tmp_path, normalized=True)
    assert latest is not None
    assert latest.steps == 32
    assert os.listdir(tmp_path) == ["checkpoint_32_steps"]  # the leftover is gone


def test_a_checkpoint_of_the_same_steps_is_replaced_whole(tmp_path: Path) -> None:
    save_checkpoint(tmp_path, 32, writer(b"old model"), writer(b"old stats"))
    save_checkpoint(tmp_path, 32, writer(b"new model"), writer(b"new stats"))
    assert os.listdir(tmp_path) == ["checkpoint_32_steps"]
    (checkpoint,) = find_checkpoints(tmp_path, normalized=True)
    assert checkpoint.model.read_bytes() == b"new model"
    assert damage(checkpoint) is None


def test_leftovers_of_killed_writes_are_ignored_and_removed(tmp_path: Path) -> None:
    save_checkpoint(tmp_path, 32, writer(b"model"), writer(b"stats"))
    (tmp_path / ".partial_checkpoint_64_steps_0123abcd").mkdir()
    (tmp_path / ".partial_checkpoint_64_steps_0123abcd" / "model.zip").write_bytes(b"mod")
    (tmp_path / ".stale_checkpoint_32_steps").mkdir()
    (tmp_path / ".model_96_steps.partial.zip").write_bytes(b"m")  # a partial file
    assert checkpoints_of(tmp_path) == [32]
    remove_leftovers(tmp_path)
    assert os.listdir(tmp_path) == ["checkpoint_32_steps"]


@pytest.mark.parametrize(
    ("harm", "named"),
    [
        (lambda c: c.joinpath("model.zip").write_bytes(b"mod"), "model.zip does not match"),
        (lambda c: c.joinpath("vecnormalize.pkl").write_bytes(b"STATS"), "vecnormalize.pkl"),
        (lambda c: c.joinpath("vecnormalize.pkl").unlink(), "vecnormalize.pkl is missing"),
        (lambda c: c.joinpath("manifest.json").write_text("{"), "manifest.json cannot be read"),
        (lambda c: c.joinpath("manifest.json").unlink(), "manifest.json cannot be read"),
    ],
    ids=["truncated", "same-size-changed", "missing", "bad-manifest", "no-manifest"],
)
def test_damage_is_found_and_named(
    tmp_path: Path, harm: Callable[[Path], object], named: str
) -> None:
    path = save_checkpoint(tmp_path, 32, writer(b"model"), writer(b"stats"))
    harm(path)
    (checkpoint,) = find_checkpoints(tmp_path, normalized=True)
    problem = damage(checkpoint)
    assert problem is not None
    assert named in problem


def test_a_damaged_latest_is_refused_naming_the_previous_complete_one(tmp_path: Path) -> None:
    for steps in (32, 64, 96):
        save_checkpoint(tmp_path, steps, writer(b"model %d" % steps), writer(b"stats"))
    for steps in (64, 96):  # the one before the latest is damaged too
        (tmp_path / f"checkpoint_{steps}_steps" / "model.zip").write_bytes(b"mo")
    with pytest.raises(ValueError) as caught:
        resumable_checkpoint(tmp_path, normalized=True)
    message = str(caught.value)
    assert str(tmp_path / "checkpoint_96_steps") in message
    assert "the previous complete one is checkpoint_32_steps (32 steps)" in message
    assert "delete" in message
    shutil.rmtree(tmp_path / "checkpoint_96_steps")
    with pytest.raises(ValueError, match="checkpoint_64_steps is damaged"):
        resumable_checkpoint(tmp_path, normalized=True)
    shutil.rmtree(tmp_path / "checkpoint_64_steps")
    assert resumable_checkpoint(tmp_path, normalized=True).steps == 32


def test_a_damaged_only_checkpoint_says_there_is_none_before_it(tmp_path: Path) -> None:
    save_checkpoint(tmp_path, 32, writer(b"model"), writer(b"stats"))
    (tmp_path / "checkpoint_32_steps" / "model.zip").write_bytes(b"")
    with pytest.raises(ValueError, match="no complete checkpoint before it"):
        resumable_checkpoint(tmp_path, normalized=True)


def test_no_checkpoint_is_none(tmp_path: Path) -> None:
    assert resumable_checkpoint(tmp_path / "absent", normalized=True) is None
    assert resumable_checkpoint(tmp_path, normalized=True) is None


def test_pairs_of_the_old_layout_are_read_when_complete(tmp_path: Path) -> None:
    for steps in (32, 64):
        (tmp_path / f"model_{steps}_steps.zip").write_bytes(b"model")
    (tmp_path / "vecnormalize_32_steps.pkl").write_bytes(b"stats")  # 64's was never written
    (old,) = find_checkpoints(tmp_path, normalized=True)
    assert (old.steps, old.stats, old.manifest) == (
        32,
        tmp_path / "vecnormalize_32_steps.pkl",
        None,
    )
    assert damage(old) is None
    assert checkpoints_of(tmp_path, normalized=False) == [32, 64]
    save_checkpoint(tmp_path, 32, writer(b"model"), writer(b"stats"))
    assert find_checkpoints(tmp_path, normalized=True)[0].path == tmp_path / "checkpoint_32_steps"


# --- training runs killed for real -------------------------------------------------------


KILL_AT_SAVE = """
import os, signal, sys
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

kill_at, saves = int(sys.argv[1]), 0

def counted(save):
    def save_or_die(self, *args, **kwargs):
        global saves
        saves += 1
        if saves == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
        return save(self, *args, **kwargs)
    return save_or_die

BaseAlgorithm.save = counted(BaseAlgorithm.save)
VecNormalize.save = counted(VecNormalize.save)
from agents.train_ppo import main
sys.exit(main(sys.argv[2:]))
"""
"""train_ppo's main, killed with SIGKILL as it starts its kill_at-th write of a model or
of statistics (a checkpoint writes its model, then its statistics)."""


def train_killed_at_save(kill_at: int, *args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", KILL_AT_SAVE, str(kill_at), *map(str, args)],
        cwd=ROOT, env=environment(), capture_output=True, text=True, timeout=600,
    )  # fmt: skip


class Training:
    """train_ppo in a subprocess whose output is read as it comes (so that it never
    blocks on a full pipe), to be killed at any moment."""

    def __init__(self, *args: str | Path) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "agents.train_ppo", *map(str, args)],
            cwd=ROOT, env=environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        self.stdout: list[str] = []
        self.stderr: list[str] = []
        self.resumed = threading.Event()
        self.readers = [
            threading.Thread(target=self._read, args=(self.process.stdout, self.stdout)),
            threading.Thread(target=self._read, args=(self.process.stderr, self.stderr)),
        ]
        for reader in self.readers:
            reader.start()

    def _read(self, stream, lines: list[str]) -> None:
        for line in stream:
            lines.append(line)
            if RESUMING.match(line.strip()):
                self.resumed.set()

    def wait_for_decision(self) -> tuple[int, str] | None:
        """(steps, path) of the checkpoint it resumes from, or None if it exited first."""
        deadline = time.monotonic() + DECISION_TIMEOUT
        while not self.resumed.wait(0.05):
            assert time.monotonic() < deadline, "no decision: " + "".join(self.stderr)[-3000:]
            if self.process.poll() is not None:
                self.finish()
                if not self.resumed.is_set():
                    return None
        match = RESUMING.search("".join(self.stdout))
        return int(match.group(2)), match.group(1)

    def kill(self) -> None:
        self.process.send_signal(signal.SIGKILL)
        self.finish()

    def finish(self, timeout: float = DECISION_TIMEOUT) -> int:
        self.process.wait(timeout)
        for reader in self.readers:
            reader.join(timeout)
        return self.process.returncode

    def error(self) -> str:
        return "".join(self.stderr)


def test_kills_between_a_model_and_its_statistics_leave_a_resumable_run(
    tmp_path: Path,
) -> None:
    """Killed between checkpoint 64's model and its statistics, the run resumes from 32;
    killed between the final model and its statistics, it is not evaluated (with half a
    pair) but resumes and finishes."""
    config = write_config(tmp_path / "killable.yaml", **KILLABLE)
    run_dir = tmp_path / "run"
    total = 4 * ROLLOUT  # checkpoints at 32, 64, 96, 128: two writes each
    killed = train_killed_at_save(
        4, "--config", config, "--total-timesteps", total, "--run-dir", run_dir
    )
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-3000:]
    # Resumed from 32, it writes 64 to 128 (6 writes) and is killed at the final pair's second.
    resumed = train_killed_at_save(8, "--resume", run_dir)
    assert resumed.returncode == -signal.SIGKILL, resumed.stderr[-3000:]
    assert f"resuming from {run_dir / 'checkpoints' / 'checkpoint_32_steps'} at 32 steps" in (
        resumed.stdout
    )
    leftovers = [p.name for p in (run_dir / "checkpoints").iterdir() if p.name.startswith(".")]
    assert leftovers == []  # the first kill's half-written checkpoint 64 was removed
    evaluation = run_module("agents.evaluate", "--policy", run_dir, "--episodes", 1)
    assert_exit_2_with_one_line(evaluation, str(run_dir), "final_model.zip", "--resume")
    finished = run_module("agents.train_ppo", "--resume", run_dir)
    assert finished.returncode == 0, finished.stderr[-3000:]
    assert f"checkpoint_128_steps at {total} steps" in finished.stdout
    assert checkpoints_of(run_dir / "checkpoints") == [32, 64, 96, 128]
    assert json.loads((run_dir / "metrics.json").read_text())["timesteps"] == total


def latest_checkpoint_model(run_dir: Path) -> Path:
    """The model file of the run's latest checkpoint (in either layout)."""
    models = (run_dir / "checkpoints").rglob("*.zip")
    return max(models, key=lambda p: int(re.search(r"(\d+)_steps", str(p)).group(1)))


@pytest.fixture
def damaged_run(smoke_run: Path, tmp_path: Path) -> Path:
    """A copy of the smoke run (checkpoints at 1024 and 2048 steps) whose latest
    checkpoint's model was truncated to half its size."""
    run_dir = tmp_path / "run"
    shutil.copytree(smoke_run, run_dir)
    model = latest_checkpoint_model(run_dir)
    with model.open("r+b") as file:
        file.truncate(model.stat().st_size // 2)
    return run_dir


def test_a_truncated_latest_checkpoint_is_refused_naming_the_previous(damaged_run: Path) -> None:
    result = run_module("agents.train_ppo", "--resume", damaged_run)
    assert_exit_2_with_one_line(
        result, "checkpoint_2048_steps is damaged", "model.zip", "checkpoint_1024_steps", "delete"
    )
    shutil.rmtree(damaged_run / "checkpoints" / "checkpoint_2048_steps")
    training = Training("--resume", damaged_run)
    try:
        decision = training.wait_for_decision()
        assert decision == (1024, str(damaged_run / "checkpoints" / "checkpoint_1024_steps")), (
            training.error()[-3000:]
        )
    finally:
        training.kill()


def test_a_checkpoint_that_fails_to_load_is_refused_naming_the_previous(
    damaged_run: Path,
) -> None:
    """A manifest that matches a damaged model (rewritten after the fact): only loading
    it finds the damage."""
    checkpoint = damaged_run / "checkpoints" / "checkpoint_2048_steps"
    manifest = json.loads((checkpoint / "manifest.json").read_text())
    data = (checkpoint / "model.zip").read_bytes()
    manifest["files"]["model.zip"] = {
        "bytes": len(data),
        "sha256": hashlib.sha256(data).hexdigest(),
    }
    (checkpoint / "manifest.json").write_text(json.dumps(manifest))
    result = run_module("agents.train_ppo", "--resume", damaged_run)
    assert_exit_2_with_one_line(
        result, "checkpoint_2048_steps is damaged", "fails to load", "checkpoint_1024_steps"
    )


def wait_for_training_to_start(training: Training, run_dir: Path, started: float) -> None:
    """Until a fresh run has written its config.yaml (just before it starts training) or
    exited."""
    config = run_dir / "config.yaml"
    deadline = time.monotonic() + DECISION_TIMEOUT
    while not (config.is_file() and config.stat().st_mtime >= started):
        assert time.monotonic() < deadline, "training never started: " + training.error()[-3000:]
        if training.process.poll() is not None:
            return
        time.sleep(0.02)


def kill_and_resume(
    run_dir: Path, config: Path, total: int, kills: int, seed: int, longest_delay: float
) -> list[str]:
    """Train `total` steps, SIGKILLed `kills` times, each at a seeded random moment up to
    `longest_delay` seconds into a session's training, and resumed after each kill: every
    resume must take a complete checkpoint, never an older one than the last, or (before
    the first checkpoint) refuse with one error line. Returns what each kill hit and
    what followed it."""
    rng = random.Random(seed)
    fresh = ("--config", config, "--total-timesteps", total, "--run-dir", run_dir)
    outcomes: list[str] = []
    last_steps = None
    started = time.time()
    training = Training(*fresh)
    wait_for_training_to_start(training, run_dir, started)
    for _ in range(kills):
        try:
            training.process.wait(rng.uniform(0.0, longest_delay))
            break  # it finished before the kill
        except subprocess.TimeoutExpired:
            training.kill()
        checkpoints = run_dir / "checkpoints"
        hit = "mid-write" if any(checkpoints.glob(".partial_*")) else "between writes"
        training = Training("--resume", run_dir)
        decision = training.wait_for_decision()
        if decision is None:
            assert training.process.returncode == 2, training.error()[-3000:]
            assert_one_error_line(training.error(), "--resume")
            assert any(reason in training.error() for reason in NO_CHECKPOINT_YET), training.error()
            assert last_steps is None, "a resume found no checkpoint after one had been taken"
            outcomes.append(f"{hit}: none yet")
            started = time.time()
            training = Training(*fresh)
            wait_for_training_to_start(training, run_dir, started)
            continue
        steps, path = decision
        assert path == str(checkpoints / f"checkpoint_{steps}_steps")
        assert steps % ROLLOUT == 0
        assert last_steps is None or steps >= last_steps
        last_steps = steps
        outcomes.append(f"{hit}: resumed at {steps}")
    assert training.finish() == 0, training.error()[-3000:]
    return outcomes


def assert_finished_cleanly(run_dir: Path, total: int) -> None:
    assert json.loads((run_dir / "metrics.json").read_text())["timesteps"] == total
    checkpoints = find_checkpoints(run_dir / "checkpoints", normalized=True)
    assert [c.steps for c in checkpoints] == list(range(ROLLOUT, total + 1, ROLLOUT))
    assert [damage(c) for c in checkpoints] == [None] * len(checkpoints)
    hidden = [p.name for d in (run_dir, run_dir / "checkpoints") for p in d.iterdir()]
    assert [name for name in hidden if name.startswith(".")] == []
    assert (run_dir / "final_model.zip").is_file()
    assert (run_dir / "vecnormalize.pkl").is_file()


@pytest.mark.parametrize(
    ("kills", "seed", "total", "longest_delay"),
    [
        (3, 0, 16 * ROLLOUT, 1.0),
        pytest.param(12, 1, 256 * ROLLOUT, 1.0, marks=pytest.mark.slow),
    ],
)
def test_random_kills_always_leave_a_resumable_run(
    tmp_path: Path, kills: int, seed: int, total: int, longest_delay: float
) -> None:
    config = write_config(tmp_path / "killable.yaml", **KILLABLE)
    run_dir = tmp_path / "run"
    outcomes = kill_and_resume(run_dir, config, total, kills, seed, longest_delay)
    print("kills:", outcomes)
    assert_finished_cleanly(run_dir, total)
