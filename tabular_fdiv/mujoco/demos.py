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

__all__ = ["load_demos", "check_demo_sizes", "cuda_unavailable", "check_device_name", "NVIDIA_DRIVER", "DEVICES"]

#: The devices a run trains on.
DEVICES = ("cpu", "cuda")
#: The file a loaded NVIDIA kernel driver shows on Linux (without it no CUDA device can be used).
NVIDIA_DRIVER = "/proc/driver/nvidia/version"


def load_demos(path: str | Path) -> dict[str, np.ndarray]:
    """``observations`` and ``actions`` of a demonstration file: 2-D arrays of real floats, finite, of equal
    length; its ``episode_returns`` where it has them (``fdiv mujoco expert`` writes them) one finite real
    float per episode; anything else (complex values, integers, text, nan) is refused in one line naming the
    file.  A FIFO or a device is refused before it is opened."""
    from tabular_fdiv import inputs

    try:
        inputs.input_file("demos", path)
    except FdivError as e:  # no such file, a FIFO, a device behind a link: refused before np.load opens it
        raise FdivError(f"demos: cannot read {path}: {str(e).partition(': ')[2]}") from None
    try:
        with np.load(path) as z:
            demos = {k: z[k] for k in ("observations", "actions")}
            returns = z["episode_returns"] if "episode_returns" in z.files else None
    except (AttributeError, TypeError):  # np.load gave one array (a .npy file), not an archive
        raise FdivError(f"demos: cannot read {path}: a .npy array, not an .npz archive") from None
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as e:
        why = "not a numpy .npz archive" if "pickle" in str(e) else (str(e) or type(e).__name__)
        raise FdivError(f"demos: cannot read {path}: {why}"[:300]) from None
    if demos["observations"].ndim != 2 or demos["actions"].ndim != 2 \
            or len(demos["observations"]) != len(demos["actions"]):
        raise FdivError(f"demos: expected 2-D observations and actions of equal length in {path}")
    for k, x in demos.items():
        if not np.issubdtype(x.dtype, np.floating) or not len(x) or not x.shape[1]:
            raise FdivError(f"demos: {k} in {path} must be a non-empty array of real floats (got dtype {x.dtype}, "
                            f"shape {x.shape})")
        bad = ~np.isfinite(x)
        if bad.any():
            row = int(np.flatnonzero(bad.any(axis=1))[0])
            raise FdivError(f"demos: {k} in {path} must be finite (got {float(x[row][bad[row]][0])!r} in row {row})")
    if returns is not None:
        if returns.ndim != 1 or not len(returns) or not np.issubdtype(returns.dtype, np.floating):
            raise FdivError(f"demos: episode_returns in {path} must be a 1-D array of real floats, one per episode "
                            f"(got dtype {returns.dtype}, shape {returns.shape})")
        bad = np.flatnonzero(~np.isfinite(returns))
        if len(bad):
            raise FdivError(f"demos: episode_returns in {path} must be finite (got {float(returns[bad[0]])!r} for "
                            f"episode {int(bad[0])})")
    return demos


def check_demo_sizes(demos: dict[str, np.ndarray], env_id: str, path: str | Path) -> None:
    """Demonstrations of ``env_id``'s observation and action sizes
    (:data:`~tabular_fdiv.mujoco.runconfig.TASK_SIZES`), without gymnasium: another task's are refused in one
    line."""
    from tabular_fdiv.mujoco.runconfig import TASK_SIZES, check_task

    want = TASK_SIZES.get(check_task(env_id))
    got = (int(demos["observations"].shape[1]), int(demos["actions"].shape[1]))
    if want is not None and got != want:
        raise FdivError(f"demos: {path}: observation and action sizes {got[0]}, {got[1]} do not match {env_id}'s "
                        f"{want[0]}, {want[1]} (got demonstrations of another task)")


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
