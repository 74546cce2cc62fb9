"""Tests of the training-side code in `agents/`."""
