"""A batched 2D softbody simulator: point masses, damped springs, gas pressure and
point-in-polygon contacts, stepped by numba-compiled stages.

This package imports neither gymnasium nor pygame.
"""

from squishy_env.physics.model import Layout, Model
from squishy_env.physics.scene import Scene, load_scene
from squishy_env.physics.state import State
from squishy_env.physics.world import World

__all__ = ["Layout", "Model", "Scene", "State", "World", "load_scene"]
