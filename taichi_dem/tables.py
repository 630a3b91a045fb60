"""The flat contact tables on the host: growth, the current layer, older checkpoint orders.

A table of capacity cap holds two layers (current, previous) of cap slots per particle,
slot-major: slot (layer, i, k) at (layer cap + k) n + i
(:meth:`taichi_dem.partition.Partition.slot`).
"""

from __future__ import annotations

import numpy as np


def grown(flat: np.ndarray, n: int, cap: int, new_cap: int) -> np.ndarray:
    """A flat two-layer table (2 n cap slots, optionally vector-valued, slot-major) padded
    with zeros to new_cap slots per particle (host side)."""
    tail = flat.shape[1:]
    old = flat.reshape((2, cap, n) + tail)
    out = np.zeros((2, new_cap, n) + tail, dtype=flat.dtype)
    out[:, :cap] = old
    return out.reshape((2 * n * new_cap,) + tail)


def current_layer(flat: np.ndarray, n: int, cap: int) -> np.ndarray:
    """(n, cap, ...) view of layer 0 (the current lists) of a flat slot-major table (host)."""
    tail = flat.shape[1:]
    return np.swapaxes(flat[: cap * n].reshape((cap, n) + tail), 0, 1)


def slot_major(flat: np.ndarray, n: int, cap: int) -> np.ndarray:
    """A flat two-layer table of the particle-major order of checkpoint formats 2-6, slot
    (layer n + i) cap + k, in this version's slot-major order (host side)."""
    tail = flat.shape[1:]
    return np.ascontiguousarray(
        np.swapaxes(flat.reshape((2, n, cap) + tail), 1, 2).reshape(flat.shape)
    )
