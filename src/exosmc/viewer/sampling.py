"""The frames of a scene: their times, the sample each holds, and rows held over a run's gaps."""

from __future__ import annotations

import math

import numpy as np

#: The video's and the page's frames per second, unless asked otherwise.
FRAME_RATE = 30.0


def frame_times(duration: float, fps: float = FRAME_RATE) -> np.ndarray:
    """Frame times 0, 1/fps, .. up to ``duration`` s, (F,) s."""
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps = {fps!r}: must be a positive number of frames per second")
    return np.arange(int(math.floor(duration * fps + 1e-9)) + 1) / fps


def sample_indices(t: np.ndarray, times: np.ndarray, dt: float) -> np.ndarray:
    """Index of the sample held at each frame time (zero-order hold, the last sample after the end)."""
    k = np.floor(times / dt + 1e-9).astype(int)
    return np.clip(k, 0, len(t) - 1)


def held(values: np.ndarray) -> np.ndarray:
    """``values`` (F, m) with each row that is not finite (a run's last, diverging samples) replaced
    by the last finite row before it (zeros before any)."""
    out = np.array(values, dtype=float)
    good = np.all(np.isfinite(out), axis=1)
    if good.all():
        return out
    last = np.zeros(out.shape[1])
    for f in range(len(out)):
        if good[f]:
            last = out[f]
        else:
            out[f] = last
    return out
