"""What ``fdiv mujoco train`` checks before torch is imported (seconds): the demonstration file, with numpy
alone, and whether this machine can have a CUDA device at all.  No torch, no gymnasium."""

from __future__ import annotations

import os
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from tabular_fdiv.errors import FdivError

__all__ = ["load_demos", "cuda_unavailable", "check_device_name", "NVIDIA_DRIVER", "DEVICES"]

#: The devices a run trains on.
DEVICES = ("cpu", "cuda")
#: The file a loaded NVIDIA kernel driver shows on Linux (without it no CUDA device can be used).
NVIDIA_DRIVER = "/proc/driver/nvidia/version"


def load_demos(path: str | Path) -> dict[str, np.ndarray]:
    """``observations`` and ``actions`` of a demonstration file: 2-D, numeric, finite, of equal length;
    anything else is refused in one line naming the file."""
    try:
        with np.load(path) as z:
            demos = {k: z[k] for k in ("observations", "actions")}
    except (AttributeError, TypeError):  # np.load gave one array (a .npy file), not an archive
        raise FdivError(f"demos: cannot read {path}: a .npy array, not an .npz archive") from None
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as e:
        why = "not a numpy .npz archive" if "pickle" in str(e) else (str(e) or type(e).__name__)
        raise FdivError(f"demos: cannot read {path}: {why}"[:300]) from None
    if demos["observations"].ndim != 2 or demos["actions"].ndim != 2 \
            or len(demos["observations"]) != len(demos["actions"]):
        raise FdivError(f"demos: expected 2-D observations and actions of equal length in {path}")
    for k, x in demos.items():
        if not np.issubdtype(x.dtype, np.number) or not len(x):
            raise FdivError(f"demos: {k} in {path} must be a non-empty numeric array (got dtype {x.dtype}, "
                            f"{len(x)} rows)")
        bad = ~np.isfinite(x)
        if bad.any():
            row = int(np.flatnonzero(bad.any(axis=1))[0])
            raise FdivError(f"demos: {k} in {path} must be finite (got {float(x[row][bad[row]][0])!r} in row {row})")
    return demos


def cuda_unavailable() -> str | None:
    """Why no CUDA device can be used here, read from the machine without torch (``CUDA_VISIBLE_DEVICES``
    hiding every device, macOS, or on Linux no NVIDIA driver loaded and no WSL GPU), or ``None`` where one
    may be: then torch decides, once it is imported."""
    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if visible is not None and visible.strip() in ("", "-1"):
        return f"CUDA_VISIBLE_DEVICES={visible!r} hides every device"
    if sys.platform == "darwin":
        return "macOS has no CUDA"
    if sys.platform.startswith("linux") and not os.path.exists(NVIDIA_DRIVER) and not os.path.exists("/dev/dxg"):
        return f"no NVIDIA driver loaded: {NVIDIA_DRIVER} is missing"
    return None


def check_device_name(device: Any) -> str:
    """``cpu`` or ``cuda``, refused before torch is imported where the name is unknown or this machine can
    have no CUDA device (:func:`cuda_unavailable`); torch's own check follows in the run."""
    if device not in DEVICES:
        raise FdivError(f"device: must be cpu or cuda (got {device!r})")
    why = cuda_unavailable() if device == "cuda" else None
    if why is not None:
        raise FdivError(f"device: cuda is not available on this machine ({why}) (got 'cuda')")
    return str(device)
