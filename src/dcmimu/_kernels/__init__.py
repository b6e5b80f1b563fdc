"""Compiled per-sample math (numba). Numbers in, numbers out."""
