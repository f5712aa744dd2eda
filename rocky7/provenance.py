"""Which machine produced a result: CPU model and the numeric libraries' versions (issue 12).

A seed gives byte-identical runs on one machine; across machines (another CPU picks other SIMD paths in
NumPy, other OpenBLAS kernels, other OpenCV code paths) results are equal within the tolerances stated in
:data:`rocky7.harness.summary.SUMMARY_TOLERANCES`.  Every run summary, and so every row of a batch table,
records the machine that produced it.
"""

from __future__ import annotations

import functools
import platform
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo, else what the platform module says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


@functools.cache
def machine_info() -> dict[str, str]:
    """{"cpu", "numpy", "opencv", "python"} of this process's machine (computed once per process)."""
    import cv2
    import numpy as np

    return {"cpu": cpu_model(), "numpy": np.__version__, "opencv": cv2.__version__,
            "python": platform.python_version()}
