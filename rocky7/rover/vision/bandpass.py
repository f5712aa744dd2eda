"""Stage 3: band-pass filter (difference of Gaussians).

Removes the brightness offset and gain differences between the two cameras (low
frequencies) and the pixel noise (highest frequencies) before correlation, as the
band-pass pyramid images of the paper do.  sigma_lo / sigma_hi are project choices
for images at the processing level (see ``PipelineConfig``).
"""

from __future__ import annotations

import cv2
import numpy as np

from rocky7.rover.vision.buffers import recycled, scratch


def bandpass(img: np.ndarray, sigma_lo: float = 0.6, sigma_hi: float = 3.0) -> np.ndarray:
    """(H, W) float32 = G(sigma_lo) * img - G(sigma_hi) * img, in the image's units [DN].  The
    intermediate images are this thread's scratch and the result a recycled array (buffers.py)."""
    img = np.asarray(img)
    f = scratch("bandpass.f", img.shape, np.float32)
    np.copyto(f, img, casting="unsafe")  # as img.astype(np.float32)
    fine = cv2.GaussianBlur(f, (0, 0), sigma_lo, dst=scratch("bandpass.fine", img.shape, np.float32)) \
        if sigma_lo > 0 else f
    coarse = cv2.GaussianBlur(f, (0, 0), sigma_hi, dst=scratch("bandpass.coarse", img.shape, np.float32))
    return np.subtract(fine, coarse, out=recycled("bandpass", img.shape, np.float32))
