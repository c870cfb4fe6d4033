"""A text overlay drawn onto a rendered image on the CPU (PIL), not in GL.

Drawing text in GL would mean a font atlas per context; PIL on a (H, W, 3) uint8
array costs well under a millisecond at 640x480 and works the same on any image.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

COLLISION_RGB = (220, 20, 20)


@lru_cache(maxsize=8)
def _font(size: int) -> ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=size)  # scalable built-in font (Pillow >= 10.1, FreeType)
    except (TypeError, OSError):  # an older Pillow or no FreeType: fixed bitmap font
        return ImageFont.load_default()


def draw_overlay(image: np.ndarray, *, time_s: float, queue_length: int, flow: str,
                 colliding: bool, distance_m: float | None = None) -> np.ndarray:
    """Return a copy of `image` (H, W, 3) uint8 with the clock (s), the distance
    walked (m), the queue length and the flow top left, and a red "COLLISION" tag
    top right when `colliding`. Text size scales with the image height."""
    img = Image.fromarray(image)
    draw = ImageDraw.Draw(img, "RGBA")
    size = max(9, image.shape[0] // 28)
    font = _font(size)
    pad = max(2, size // 3)
    parts = [f"t {time_s:6.2f} s"]
    if distance_m is not None:
        parts.append(f"d {distance_m:5.2f} m")
    parts += [f"queue {queue_length}", f"flow {flow}"]
    text = "   ".join(parts)
    box = draw.textbbox((pad, pad), text, font=font)
    draw.rectangle((box[0] - pad, box[1] - pad, box[2] + pad, box[3] + pad), fill=(0, 0, 0, 150))
    draw.text((pad, pad), text, font=font, fill=(255, 255, 255, 255))
    if colliding:
        tag = "COLLISION"
        w = draw.textbbox((0, 0), tag, font=font)[2]
        x = image.shape[1] - w - 2 * pad
        box = draw.textbbox((x, pad), tag, font=font)
        draw.rectangle((box[0] - pad, box[1] - pad, box[2] + pad, box[3] + pad), fill=COLLISION_RGB + (255,))
        draw.text((x, pad), tag, font=font, fill=(255, 255, 255, 255))
    return np.asarray(img)
