"""Scenes shipped with squishy_env, installed as the package `squishy_env.scenes`."""
