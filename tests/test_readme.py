"""README.md: its links stay inside the repository, and the spec card's short summary
(the card itself is the env's docstring) says what the code does."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import gymnasium as gym

from squishy_env.task import FORCE_PER_WEIGHT, SAFE_IMPACT_SPEED, TaskConfig

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
LINK = re.compile(r"\]\(([^)\s]+)\)")


def test_links_name_files_of_the_repository():
    assert "../" not in README  # no folder outside the repository
    for target in LINK.findall(README):
        if re.match(r"[a-z]+://", target):
            continue
        path = (ROOT / target.split("#")[0]).resolve()
        assert path.is_relative_to(ROOT) and path.exists(), target


def test_spec_card_summary_matches_the_code():
    summary = " ".join(README.split("In short:")[1].split("\n\n")[0].split())
    env = gym.make("SquishyDrop-v0")
    try:
        assert f"`Box(-1, 1, {env.action_space.shape})`" in summary
        assert f"float32 {env.observation_space.shape}" in README  # the quickstart's comment
        assert f"after {env.spec.max_episode_steps} steps" in summary
    finally:
        env.close()
    assert f"full = {FORCE_PER_WEIGHT:g} x its weight" in summary
    assert f"touchdown of at most {SAFE_IMPACT_SPEED:g} m/s" in summary
    arguments = ", ".join(f"`{field.name}`" for field in dataclasses.fields(TaskConfig))
    assert f"Arguments: {arguments}." in summary
