"""Helpers shared by the renderer tests."""
from __future__ import annotations

import numpy as np


def still(renderer, frame) -> np.ndarray:
    """Render one frame with a fresh camera (no smoothing carried over from
    whatever the shared renderer drew before)."""
    renderer.camera.reset()
    return renderer.render(frame)


def red_mask(image: np.ndarray) -> np.ndarray:
    """(H, W) bool: saturated red pixels (only collisions are drawn that colour)."""
    rgb = image.astype(int)
    return (rgb[..., 0] > 140) & (rgb[..., 1] < 70) & (rgb[..., 2] < 70)


def centre(image: np.ndarray, frac: float = 0.5) -> np.ndarray:
    h, w = image.shape[:2]
    dh, dw = int(h * frac / 2), int(w * frac / 2)
    return image[h // 2 - dh:h // 2 + dh, w // 2 - dw:w // 2 + dw]
