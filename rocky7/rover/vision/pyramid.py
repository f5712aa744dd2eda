"""Stage 2: image pyramid (Gaussian, ``cv2.pyrDown``): the paper processes low-resolution images."""

from __future__ import annotations

import cv2
import numpy as np


def pyramid(img: np.ndarray, levels: int) -> list[np.ndarray]:
    """``[img, img/2, ..., img/2**levels]``; each level blurs with the 5x5 Gaussian and halves."""
    out = [img]
    for _ in range(levels):
        out.append(cv2.pyrDown(out[-1]))
    return out


def reduce_mask(mask: np.ndarray, levels: int) -> np.ndarray:
    """A validity mask at pyramid ``levels``: a coarse pixel is valid only if all its fine pixels are."""
    m = mask.astype(np.uint8)
    for _ in range(levels):
        m = cv2.erode(m, np.ones((3, 3), np.uint8))
        h, w = m.shape
        m = cv2.resize(m, ((w + 1) // 2, (h + 1) // 2), interpolation=cv2.INTER_NEAREST)
    return m > 0
