"""Resource guards: estimate the memory a computation needs from its inputs and refuse before allocating.

Every command estimates the memory it is about to use (states, actions,
horizon, class size, points, samples, repetitions, seeds) and calls
:func:`require` before the first large allocation; an estimate over the limit
raises :class:`~tabular_fdiv.errors.FdivError` naming the parameter and the
estimate.  The limit is half of the memory the machine has available
(``MemAvailable`` on Linux) unless set with :func:`set_memory_limit` (the
command line's ``fdiv --max-memory SIZE``).
"""

from __future__ import annotations

from contextlib import AbstractContextManager, contextmanager, nullcontext
from contextvars import ContextVar
import math
import os
import re
import time
from collections.abc import Iterator
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # concurrent.futures loads with the first threaded product, not with every command
    from concurrent.futures import ThreadPoolExecutor

from .errors import FdivError

__all__ = ["available_memory", "memory_limit", "set_memory_limit", "limited_memory", "require", "parse_size",
           "format_size", "recorded_estimates", "FLOAT", "PY_FLOAT", "blas_threads", "THREADED_MIN_ENTRIES",
           "THREADED_MIN_NNZ", "machine_cores", "sparse_threads", "limited_threads", "thread_pool"]

#: Bytes per float64 array entry.
FLOAT = 8
#: Bytes per float in a report: what printing an array costs (a Python float and its list slot, 32; its
#: indented JSON chunk while ``json.dumps`` collects them, about 100; the joined text and the printed copy, about
#: 60), measured against tracemalloc's peak by tests/test_memory_estimates.py.
PY_FLOAT = 192

_LIMIT: ContextVar[int | None] = ContextVar("memory_limit", default=None)
_RECORD: ContextVar[list[tuple[str, float, str]] | None] = ContextVar("recorded_estimates", default=None)


_SEEN: list[float] = [-1.0, 0.0]  # (monotonic time, bytes) of the last reading
#: Seconds a reading of the available memory is reused (guards run in every kernel call; a read costs ~10 us).
MEMINFO_TTL = 0.5


def available_memory() -> int:
    """Bytes of memory available now (``MemAvailable``; else physical memory; else 8 GiB).

    A reading is reused for :data:`MEMINFO_TTL` seconds.
    """
    now = time.monotonic()
    if 0 <= now - _SEEN[0] < MEMINFO_TTL:
        return int(_SEEN[1])
    out = _read_available()
    _SEEN[0], _SEEN[1] = now, float(out)
    return out


def _read_available() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def memory_limit() -> int:
    """The limit in bytes: the one set, else half of :func:`available_memory`."""
    set_ = _LIMIT.get()
    return set_ if set_ is not None else available_memory() // 2


def set_memory_limit(nbytes: int | None) -> None:
    """Set the limit for this context (``None``: back to half the available memory)."""
    if nbytes is not None and (isinstance(nbytes, bool) or int(nbytes) < 1):
        raise FdivError(f"max-memory: must be a positive size, got {nbytes!r}")
    _LIMIT.set(None if nbytes is None else int(nbytes))


@contextmanager
def limited_memory(nbytes: int | None) -> Iterator[None]:
    """A ``with`` block under another limit."""
    token = _LIMIT.set(None if nbytes is None else int(nbytes))
    try:
        yield
    finally:
        _LIMIT.reset(token)


@contextmanager
def recorded_estimates() -> Iterator[list[tuple[str, float, str]]]:
    """A ``with`` block that collects every estimate :func:`require` is asked, as ``(parameter, bytes, what)``.

    For tests that hold each estimate against the measured peak; nested blocks each see their own calls.
    """
    record: list[tuple[str, float, str]] = []
    token = _RECORD.set(record)
    try:
        yield record
    finally:
        _RECORD.reset(token)


_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "kib": 2**10, "m": 1e6, "mb": 1e6, "mib": 2**20,
          "g": 1e9, "gb": 1e9, "gib": 2**30, "t": 1e12, "tb": 1e12, "tib": 2**40}


def parse_size(text: str) -> int:
    """``"8GiB"``, ``"500M"``, ``"2e9"`` (bytes) -> bytes."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)\s*", str(text))
    if not m or m.group(2).lower() not in _UNITS:
        raise FdivError(f"max-memory: expected a size such as 8GiB, 500MB or 2e9, got {text!r}")
    value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not math.isfinite(value) or value >= 2**63:
        raise FdivError(f"max-memory: must be a finite size below 8 EiB, got {text!r}")
    if value < 1:
        raise FdivError(f"max-memory: must be at least 1 byte, got {text!r}")
    return int(value)


def format_size(nbytes: float) -> str:
    """Bytes as a short human size (``"241 GiB"``)."""
    if not math.isfinite(nbytes):
        return "unbounded"
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{int(nbytes)} B"


def require(parameter: str, nbytes: float, what: str) -> None:
    """Refuse (one line naming ``parameter`` and the estimate) when ``nbytes`` exceed the limit.

    Args:
        parameter: the input that drives the size (``horizon``, ``points``, ``rows, cols``, ...).
        nbytes: the estimate, in bytes (a float: products of sizes may exceed any integer type).
        what: what would be allocated, for the message.
    """
    record = _RECORD.get()
    if record is not None:
        record.append((parameter, float(nbytes), what))
    limit = memory_limit()
    if not nbytes <= limit:  # also refuses nan
        raise FdivError(f"{parameter}: {what} would need about {format_size(nbytes)}, over the memory limit "
                        f"{format_size(limit)} (half the available memory by default; fdiv --max-memory SIZE)")


#: A dense product over fewer matrix entries than this runs on one BLAS thread (:func:`blas_threads`): below
#: it a second thread saves less than it costs to start, and on a busy machine it can stall on a loaded core.
THREADED_MIN_ENTRIES = 1 << 22
_CONTROLLER: list = []  # [threadpoolctl.ThreadpoolController or None], made on first use


def _blas_libraries() -> list:
    """threadpoolctl's controllers of the loaded BLAS libraries (empty without threadpoolctl), found once."""
    if not _CONTROLLER:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # optional at run time: without it products keep BLAS's own thread choice
            _CONTROLLER.append([])
        else:
            libs = ThreadpoolController().lib_controllers
            _CONTROLLER.append([lib for lib in libs if lib.user_api == "blas"])
    return _CONTROLLER[0]


@contextmanager
def _one_thread(libs: list, before: list[int]) -> Iterator[None]:
    for lib in libs:
        lib.set_num_threads(1)
    try:
        yield
    finally:
        for lib, n in zip(libs, before):
            lib.set_num_threads(n)


def blas_threads(entries: float) -> AbstractContextManager:
    """A ``with`` block for dense products over ``entries`` matrix entries each: one BLAS thread when small.

    Small products (under :data:`THREADED_MIN_ENTRIES`) run single-threaded;
    large ones keep the threads already set (all cores by default, or what the
    caller pinned with threadpoolctl).  A few microseconds (direct calls into
    the BLAS library), and no change at all when BLAS already runs one thread.
    """
    if entries >= THREADED_MIN_ENTRIES:
        return nullcontext()
    libs = _blas_libraries()
    before = [lib.get_num_threads() for lib in libs]
    if all(n == 1 for n in before):
        return nullcontext()
    return _one_thread(libs, before)


#: A sparse matrix-vector product over at least this many stored entries runs in row blocks over the machine's
#: cores (:func:`sparse_threads`); a smaller one on the calling thread.  Handing the blocks to the pool costs
#: about 20-40 us a product; a product over 2**20 entries takes about 1-3 ms on one core (1 ns a stored entry
#: with local columns, 2-3 ns with random ones), so above it the handing-over is under 4% of one thread's time.
THREADED_MIN_NNZ = 1 << 20
_THREADS: ContextVar[int | None] = ContextVar("product_threads", default=None)
_POOL: list = []  # [(ThreadPoolExecutor, its number of workers)], made on first use, dropped in a forked child
_FORK_HOOK: list = []  # [True] once the hook that drops the pool in a forked child is registered


def machine_cores() -> int:
    """The cores this process may run on (``os.sched_getaffinity``; else ``os.cpu_count()``; else 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - a platform without affinity
        return max(1, os.cpu_count() or 1)


def sparse_threads(nnz: float) -> int:
    """Threads for one sparse matrix-vector product over ``nnz`` stored entries.

    One below :data:`THREADED_MIN_NNZ`; at or above it the machine's cores
    (:func:`machine_cores`), or the number a :func:`limited_threads` block sets.
    """
    if nnz < THREADED_MIN_NNZ:
        return 1
    cap = _THREADS.get()
    return machine_cores() if cap is None else cap


@contextmanager
def limited_threads(n: int | None) -> Iterator[None]:
    """A ``with`` block whose large sparse products run on at most ``n`` threads (``None``: the machine's cores)."""
    if n is not None and (isinstance(n, bool) or int(n) < 1):
        raise FdivError(f"threads: must be a positive number of threads, got {n!r}")
    token = _THREADS.set(None if n is None else int(n))
    try:
        yield
    finally:
        _THREADS.reset(token)


def thread_pool(workers: int) -> ThreadPoolExecutor:
    """A pool of ``workers`` threads kept for the process (made again when asked for more, or after a fork)."""
    if not _POOL or _POOL[0][1] < workers:
        from concurrent.futures import ThreadPoolExecutor

        if not _FORK_HOOK:
            os.register_at_fork(after_in_child=_POOL.clear)  # a child has none of its parent's threads
            _FORK_HOOK.append(True)
        if _POOL:
            _POOL[0][0].shutdown(wait=False)
        _POOL[:] = [(ThreadPoolExecutor(workers, thread_name_prefix="fdiv-product"), workers)]
    return _POOL[0][0]
