"""Batch plumbing shared by the block classes: arrays of any leading shape -> flat channels."""

from __future__ import annotations

import numpy as np


def as_channels(value: float | np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` broadcast to ``shape`` as a contiguous flat float array."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), shape)).ravel()


def shaped(flat: np.ndarray, shape: tuple[int, ...]) -> np.ndarray | float:
    """A flat channel array back in the block's shape (a float for shape ())."""
    return float(flat[0]) if shape == () else flat.reshape(shape)
