"""squishy_env: a Gymnasium environment backed by its own batched 2D softbody simulator."""

__version__ = "0.1.0"
