"""squishy_env: a Gymnasium environment backed by its own batched 2D softbody simulator.

Importing the package registers SquishyDrop-v0 (string entry points only, so nothing
heavy is imported until an env is made).
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_ID = "SquishyDrop-v0"

if ENV_ID not in registry:  # importing twice must not warn "Overriding environment"
    register(
        id=ENV_ID,
        entry_point="squishy_env.env:SquishyDropEnv",
        vector_entry_point="squishy_env.vector_env:SquishyDropVectorEnv",
        max_episode_steps=500,
        reward_threshold=8.0,
    )
