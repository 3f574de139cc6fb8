"""Crop -> network input, exactly as `gazepick_core::onnx::crop_tensor` does it in Rust.

Letterbox onto a black square of side max(w, h) (centred, offsets rounded down), area-resample to
side x side, channels first, RGB in [0, 1]. The golden test compares both implementations.
"""

import numpy as np


def area_weights(n_in: int, n_out: int) -> np.ndarray:
    """(n_out, n_in) matrix: output pixel i averages the source interval [i, i+1) * n_in / n_out."""
    scale = n_in / n_out
    w = np.zeros((n_out, n_in), dtype=np.float64)
    edges = np.arange(n_out + 1) * scale
    for i in range(n_out):
        a, b = edges[i], edges[i + 1]
        first = int(np.floor(a))
        last = max(min(int(np.ceil(b)), n_in), first + 1)
        for j in range(first, last):
            w[i, j] = max(min(j + 1, b) - max(j, a), 0.0) / scale
    return w


_CACHE: dict = {}


def crop_tensor(rgb: np.ndarray, side: int) -> np.ndarray:
    """rgb: (h, w, 3) uint8 -> (3, side, side) float32 in [0, 1]."""
    h, w = rgb.shape[:2]
    if h == 0 or w == 0:
        raise ValueError(f"empty crop {w}x{h}")
    l = max(w, h)
    key = (l, side)
    if key not in _CACHE:
        _CACHE[key] = area_weights(l, side).astype(np.float32)
    wl = _CACHE[key]
    ox, oy = (l - w) // 2, (l - h) // 2
    wx = wl[:, ox:ox + w]  # (side, w)
    wy = wl[:, oy:oy + h]  # (side, h)
    img = np.ascontiguousarray(rgb.transpose(2, 0, 1), dtype=np.float32)  # (3, h, w)
    out = wy @ img @ wx.T  # horizontal and vertical area passes, (3, side, side)
    return (out / np.float32(255.0)).astype(np.float32)
