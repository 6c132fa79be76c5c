"""One colour scale for speed everywhere (rerun's particles and surface, the ~/surface marker): blue at rest
to red at a top speed and above, so a colour means the same speed in every viewer and at every step."""
import numpy as np

STILL, FAST = np.array([40, 90, 220], np.float32), np.array([230, 40, 30], np.float32)


def speed_colors(speed, top):
    """RGB uint8 per value, STILL at 0 to FAST at `top` m/s and above (NaN counts as 0)."""
    s = np.clip(np.nan_to_num(np.asarray(speed, np.float32)) / top, 0.0, 1.0)[:, None]
    return ((1.0 - s) * STILL + s * FAST).astype(np.uint8)
