"""agents.evaluate and agents.video refuse to mislead: a run is evaluated on the env it
was trained on (its config.yaml) unless told otherwise, and the report says what it
ran on; a run that cannot be evaluated as it was trained, a damaged file, a bad argument
or an unwritable output path is one `error: ...` line and exit status 2, found before
any episode runs."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import agents.evaluate as evaluate_module
import agents.video as video_module
from agents.evaluate import evaluate, format_report
from tests.agents.conftest import TINY, assert_one_error_line, run_main


def assert_refused(capsys: pytest.CaptureFixture[str], *args: str | Path) -> str:
    """evaluate with `args` exits 2 with one error line, which is returned."""
    status, out, err = run_main(capsys, evaluate_module.main, *args)
    assert status == 2, err
    assert_one_error_line(err)
    assert out == ""
    return err


@pytest.fixture
def run_copy(smoke_run: Path, tmp_path: Path) -> Path:
    """A copy of the smoke run, to damage."""
    return Path(shutil.copytree(smoke_run, tmp_path / "run"))


@pytest.fixture
def no_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if any evaluation episode runs: a refusal must come first."""

    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("episodes ran before the refusal")

    monkeypatch.setattr(evaluate_module, "run_episodes", forbidden)


# --- what the report says it ran on --------------------------------------------------------


def test_a_run_is_evaluated_on_what_it_was_trained_on(smoke_run: Path) -> None:
    report = evaluate(str(smoke_run), 2, seed=0)
    assert report["env_kwargs"] == {}
    assert report["max_episode_steps"] == TINY["max_episode_steps"]
    assert 1 <= report["mean_episode_length"] <= TINY["max_episode_steps"]
    assert report["observation_normalization"] == str(smoke_run / "vecnormalize.pkl")
    assert report["trained_with"] == {"env_kwargs": {}, "max_episode_steps": 100}
    assert report["differs_from_training"] == []
    text = format_report(report)
    assert "env_kwargs {}, max_episode_steps 100\n" in text
    assert f"normalisation {smoke_run / 'vecnormalize.pkl'}" in text
    assert "trained with" not in text


def test_what_differs_from_training_is_stated(smoke_run: Path) -> None:
    report = evaluate(str(smoke_run), 2, seed=0, env_kwargs={"wind": 1.0}, max_episode_steps=20)
    assert (report["env_kwargs"], report["max_episode_steps"]) == ({"wind": 1.0}, 20)
    assert report["mean_episode_length"] <= 20
    assert report["differs_from_training"] == ["env_kwargs", "max_episode_steps"]
    assert "(trained with env_kwargs {}, max_episode_steps 100)" in format_report(report)


def test_a_scripted_policy_reports_the_registered_defaults() -> None:
    report = evaluate("heuristic", 1, seed=0)
    assert (report["env_kwargs"], report["max_episode_steps"]) == ({}, 500)
    assert report["observation_normalization"] is None
    assert report["trained_with"] is None
    assert "normalisation none" in format_report(report)


# --- runs that cannot be evaluated as they were trained ---------------------------------------


def test_a_normalised_run_without_its_statistics_is_refused(
    run_copy: Path, capsys: pytest.CaptureFixture[str], no_episodes: None
) -> None:
    (run_copy / "vecnormalize.pkl").unlink()
    err = assert_refused(capsys, "--policy", run_copy, "--episodes", 2)
    assert "normalize: true" in err
    assert "vecnormalize.pkl is missing" in err


def test_a_run_of_another_env_is_refused(
    run_copy: Path, capsys: pytest.CaptureFixture[str], no_episodes: None
) -> None:
    config = run_copy / "config.yaml"
    config.write_text(config.read_text().replace("SquishyDrop-v0:", "Pendulum-v1:"))
    err = assert_refused(capsys, "--policy", run_copy, "--episodes", 2)
    assert str(run_copy) in err
    assert "Pendulum-v1" in err


def test_a_run_without_its_config_is_refused(
    run_copy: Path, capsys: pytest.CaptureFixture[str], no_episodes: None
) -> None:
    (run_copy / "config.yaml").unlink()
    err = assert_refused(capsys, "--policy", run_copy, "--episodes", 2)
    assert "no config.yaml" in err


@pytest.mark.parametrize("name", ["vecnormalize.pkl", "final_model.zip"])
def test_a_truncated_file_of_the_run_is_refused(
    run_copy: Path, capsys: pytest.CaptureFixture[str], no_episodes: None, name: str
) -> None:
    path = run_copy / name
    with path.open("r+b") as file:
        file.truncate(path.stat().st_size // 2)
    err = assert_refused(capsys, "--policy", run_copy, "--episodes", 2)
    assert f"{path} cannot be read, it is damaged" in err


def test_statistics_of_other_observations_are_refused(
    run_copy: Path, smoke_run: Path, capsys: pytest.CaptureFixture[str], no_episodes: None
) -> None:
    shutil.copy(smoke_run / "config.yaml", run_copy / "vecnormalize.pkl")  # not a pickle
    err = assert_refused(capsys, "--policy", run_copy, "--episodes", 2)
    assert "vecnormalize.pkl" in err


# --- bad arguments ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--env-kwargs", "[1]"], "--env-kwargs: must be a JSON mapping"),
        (["--env-kwargs", "{num_pegs: 2"], "--env-kwargs: not valid JSON"),
        (["--env-kwargs", '{"max_episode_steps": 5}'], "--max-episode-steps"),
        (["--env-kwargs", '{"render_mode": "human"}'], "--env-kwargs.render_mode"),
        (["--env-kwargs", '{"num_pegs": 99}'], "num_pegs"),
        (["--seed", "-1"], "--seed: must be >= 0"),
        (["--episodes", "0"], "--episodes: must be >= 1"),
        (["--max-episode-steps", "0"], "--max-episode-steps: must be >= 1"),
    ],
)
def test_bad_arguments_are_refused_before_any_episode(
    capsys: pytest.CaptureFixture[str], no_episodes: None, args: list[str], fragment: str
) -> None:
    err = assert_refused(capsys, "--policy", "heuristic", *args)
    assert fragment in err


@pytest.mark.parametrize("flag", ["--json", "--video"])
def test_an_unwritable_output_is_refused_before_any_episode(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_episodes: None, flag: str
) -> None:
    (tmp_path / "a_file").write_text("")
    err = assert_refused(capsys, "--policy", "heuristic", flag, tmp_path / "a_file" / "out")
    assert f"{flag}: cannot write" in err
    err = assert_refused(capsys, "--policy", "heuristic", flag, tmp_path)
    assert f"{flag}: {tmp_path} is a directory" in err


def test_the_json_report_states_what_it_ran_on(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "new_dir" / "report.json"
    status, stdout, _ = run_main(
        capsys, evaluate_module.main, "--policy", "heuristic", "--episodes", 1, "--json", out
    )
    assert status == 0
    assert "max_episode_steps 500" in stdout
    assert '"max_episode_steps": 500' in out.read_text()
    assert [p.name for p in out.parent.iterdir()] == ["report.json"]  # no probe left


# --- the video tool -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--policy", "no_such_run"], "no_such_run"),
        (["--episodes", "0"], "--episodes"),
        (["--seed", "-3"], "--seed"),
    ],
)
def test_video_refuses_bad_input_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], fragment: str
) -> None:
    status, _, err = run_main(capsys, video_module.main, "--out", tmp_path / "x.gif", *args)
    assert status == 2
    assert_one_error_line(err, fragment)
    assert not (tmp_path / "x.gif").exists()
