"""Batch plumbing shared by the block classes: arrays of any leading shape -> flat channels,
parameter vectors of the kernels' fixed sizes."""

from __future__ import annotations

import numpy as np


def as_channels(value: float | np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` broadcast to ``shape`` as a contiguous flat float array."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), shape)).ravel()


def shaped(flat: np.ndarray, shape: tuple[int, ...]) -> np.ndarray | float:
    """A flat channel array back in the block's shape (a float for shape ())."""
    return float(flat[0]) if shape == () else flat.reshape(shape)


def block_params(values: np.ndarray, size: int) -> np.ndarray:
    """A parameter vector padded with zeros to the kernel's fixed size."""
    out = np.zeros(size)
    out[: len(values)] = values
    return out
