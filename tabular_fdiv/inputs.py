"""The one set of parsers: every value that comes from a user passes through here.

Command-line text, JSON values, ``--env-arg`` strings and logged run files all
meet the same rules and fail with one error type
(:class:`~tabular_fdiv.errors.FdivError`) and one message form,
``FIELD: what is wrong (got VALUE)``:

* :func:`number` — JSON integers of any size and floats (numpy scalars too);
  text such as ``"0.5"`` or ``"1e-3"`` from the command line.  Booleans and
  other strings are refused; ``nan`` always and ``inf`` unless allowed; an
  integer beyond float range is refused *before* it is converted (no
  ``OverflowError``).
* :func:`integer` — integers (any size, checked against the range before use).
* :func:`probability` — a number in [0, 1].
* :func:`boolean` — ``true`` / ``false`` (exactly these spellings) or a bool; nothing else.
* :func:`label`, :func:`index`, :func:`choice` — strings, indices, one of a set
  (with a "did you mean").
* :func:`input_file` — a path to read: it must exist and be a regular file; a
  FIFO, a directory or a device is refused before anything opens it.
  :func:`read_input` reads one (without blocking on a FIFO swapped in).
* :func:`size` — a memory size such as ``8GiB``, ``500MB`` or ``2e9``.
* :func:`items`, :func:`distinct` — a comma-separated list option (no empty item, no item twice); any list
  whose members must differ (labels, names).
* :func:`json_text` — JSON from a user's file: a key given twice in one object is refused
  (:class:`DuplicateKeyError`; Python's ``json`` would keep the last silently).  Every JSON file the toolkit
  reads goes through it.
"""

from __future__ import annotations

import difflib
import json
import math
import os
import re
import stat
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from .errors import FdivError

__all__ = [
    "shown",
    "number",
    "integer",
    "probability",
    "boolean",
    "label",
    "index",
    "choice",
    "input_file",
    "read_input",
    "size",
    "items",
    "distinct",
    "json_text",
    "DuplicateKeyError",
    "fail",
    "refield",
    "FLOAT_MAX_INT",
]

#: Integers beyond this magnitude do not convert to a finite float (``float(10**309)`` raises).
FLOAT_MAX_INT = int(1.7976931348623157e308)
_NUMBER = re.compile(r"\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*")
_INTEGER = re.compile(r"\s*[+-]?\d+\s*")


def shown(value: Any, width: int = 80) -> str:
    """A value as a user wrote it: JSON's spelling for JSON data (``null``, ``true``), shortened."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 256:
        digits = len(str(value)) if value.bit_length() < 20_000 else int(value.bit_length() * 0.30103) + 1
        return f"{'-' if value < 0 else ''}an integer of {digits} digits"
    if isinstance(value, (str, os.PathLike)) and not isinstance(value, str):
        value = os.fspath(value)
    try:
        text = json.dumps(value, allow_nan=True)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


def fail(name: str, what: str, value: Any = None, *, got: str | None = None) -> FdivError:
    """The one error form, ``NAME: WHAT (got VALUE)``, to raise: the value as :func:`shown` spells it, or
    ``got`` as it is (a description where the value itself is too large to quote: ``shape (3, 2)``)."""
    return FdivError(f"{name}: {what} (got {shown(value) if got is None else got})")


_fail = fail


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    if lo is None and hi is None:
        return "a number"
    if hi is None:
        return f"a number {'>' if lo_open else '>='} {lo:g}"
    if lo is None:
        return f"a number {'<' if hi_open else '<='} {hi:g}"
    return f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def number(name: str, value: Any, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
           hi_open: bool = False, allow_inf: bool = False, text: bool = False) -> float:
    """A real number as a float, in the given range.

    Accepts Python and numpy integers and floats and, with ``text`` (command-line
    and ``--env-arg`` values), number text (``"0.5"``, ``"-1e-3"``, ``"inf"`` where
    allowed); refuses booleans, strings (JSON ``"0.5"`` is not a number),
    ``nan``, integers (or text) beyond float range, and infinities unless
    ``allow_inf``.
    """
    import numpy as np

    want = _range_text(lo, hi, lo_open, hi_open)
    if isinstance(value, (bool, np.bool_)):
        raise _fail(name, f"must be {want}, not a boolean", value)
    if isinstance(value, str) and text:
        low = value.strip().lower()
        if low in ("inf", "+inf", "infinity", "-inf", "-infinity"):
            v = math.inf if not low.startswith("-") else -math.inf
        elif _NUMBER.fullmatch(value):
            if _INTEGER.fullmatch(value) and len(low.lstrip("+-")) > 400:
                raise _fail(name, f"must be {want}; this one is beyond float range", value)
            v = float(value)
            if math.isinf(v):
                raise _fail(name, f"must be {want}; this one is beyond float range", value)
        else:
            raise _fail(name, f"must be {want}", value)
    elif isinstance(value, (int, np.integer)):
        iv = int(value)
        if abs(iv) > FLOAT_MAX_INT:
            raise _fail(name, f"must be {want}; this integer is beyond float range", iv)
        v = float(iv)
    elif isinstance(value, (float, np.floating)):
        v = float(value)
    else:
        raise _fail(name, f"must be {want}", value)
    if math.isnan(v):
        raise _fail(name, f"must be {want}, not nan", value)
    if math.isinf(v) and not allow_inf:
        raise _fail(name, f"must be {want} and finite", value)
    if v != 0.0 and abs(v) < sys.float_info.min:  # subnormal: no longer 16 digits, and 1 / v overflows
        raise _fail(name, f"must be {want}, and 0 or at least {sys.float_info.min:.3g} in magnitude", value)
    if lo is not None and (v < lo or (lo_open and v == lo)) or hi is not None and (v > hi or (hi_open and v == hi)):
        raise _fail(name, f"must be {want}", value)
    return v


def integer(name: str, value: Any, lo: int | None = None, hi: int | None = None, *, text: bool = False) -> int:
    """An integer in ``[lo, hi]`` (Python or numpy int, or with ``text`` integer text; floats, booleans
    refused), as an int."""
    import numpy as np

    want = ("an integer" if lo is None and hi is None else f"an integer >= {lo}" if hi is None
            else f"an integer <= {hi}" if lo is None else f"an integer in [{lo}, {hi}]")
    if isinstance(value, (bool, np.bool_)):
        raise _fail(name, f"must be {want}, not a boolean", value)
    if isinstance(value, str) and text:
        if not _INTEGER.fullmatch(value) or len(value.strip().lstrip("+-")) > 4000:
            raise _fail(name, f"must be {want}", value)
        value = int(value)
    if not isinstance(value, (int, np.integer)):
        raise _fail(name, f"must be {want}", value)
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise _fail(name, f"must be {want}", v)
    return v


def probability(name: str, value: Any) -> float:
    """A number in [0, 1]."""
    return number(name, value, lo=0.0, hi=1.0)


def boolean(name: str, value: Any) -> bool:
    """``True`` / ``False``, or the words ``true`` / ``false`` as written (lower case, as JSON spells them);
    nothing else (not ``TRUE``, ``False``, yes, 1, off)."""
    import numpy as np

    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, str) and value in ("true", "false"):
        return value == "true"
    raise _fail(name, "must be true or false", value)


def label(name: str, value: Any, *, max_length: int = 200) -> str:
    """A non-empty string without control characters, at most ``max_length`` characters."""
    if not isinstance(value, str):
        raise _fail(name, "must be a string", value)
    if not value.strip():
        raise _fail(name, "must not be empty", value)
    if len(value) > max_length:
        raise _fail(name, f"must be at most {max_length} characters", value)
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        raise _fail(name, "must not contain control characters", value)
    return value


def index(name: str, value: Any, n: int, labels: Sequence[str] = ()) -> int:
    """An index in ``[0, n - 1]``, or one of ``labels`` (its position)."""
    if isinstance(value, str) and value in labels:
        return list(labels).index(value)
    import numpy as np

    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not 0 <= int(value) < n:
        what = f"an index in [0, {n - 1}]" + (" or a label" if labels else "")
        raise _fail(name, f"must be {what}", value)
    return int(value)


def choice(name: str, value: Any, options: Iterable[str], *, case_sensitive: bool = False) -> str:
    """One of ``options`` (matched ignoring case unless ``case_sensitive``), its spelling in ``options``."""
    opts = list(options)
    if isinstance(value, str):
        key = value.strip()
        for o in opts:
            if key == o or (not case_sensitive and key.lower() == o.lower()):
                return o
        near = difflib.get_close_matches(key, opts, n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
    else:
        hint = ""
    raise _fail(name, f"must be one of {', '.join(opts)}{hint}", value)


_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _not_regular(mode: int) -> str | None:
    for test, what in _KINDS:
        if test(mode):
            return what
    return None if stat.S_ISREG(mode) else "not a regular file"


def input_file(name: str, path: Any) -> Path:
    """A file to read: it must exist and be a regular file (a FIFO, directory or device is refused, unopened)."""
    if path is None or not isinstance(path, (str, os.PathLike)) or not str(os.fspath(path)).strip():
        raise _fail(name, "must name a file", path if not isinstance(path, os.PathLike) else os.fspath(path))
    p = Path(path)
    if "\x00" in str(p):
        raise _fail(name, "must not contain a NUL character", str(p))
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise _fail(name, "no such file", str(p)) from None
    except OSError as e:
        raise _fail(name, f"cannot read it: {e.strerror or type(e).__name__}", str(p)) from None
    what = _not_regular(st.st_mode)
    if what is not None:
        raise _fail(name, f"is {what}, not a regular file", str(p))
    return p


def read_input(name: str, path: Any, *, max_bytes: int | None = None) -> bytes:
    """The bytes of a regular file (:func:`input_file`), opened without blocking and checked again once open."""
    p = input_file(name, path)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as e:
        raise _fail(name, f"cannot read it: {e.strerror or type(e).__name__}", str(p)) from None
    try:
        st = os.fstat(fd)
        what = _not_regular(st.st_mode)
        if what is not None:
            raise _fail(name, f"is {what}, not a regular file", str(p))
        if max_bytes is not None and st.st_size > max_bytes:
            raise _fail(name, f"is {st.st_size} bytes, over the limit of {max_bytes}", str(p))
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read()
    except OSError as e:
        raise _fail(name, f"cannot read it: {e.strerror or type(e).__name__}", str(p)) from None
    finally:
        os.close(fd)


_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "kib": 2**10, "m": 1e6, "mb": 1e6, "mib": 2**20,
          "g": 1e9, "gb": 1e9, "gib": 2**30, "t": 1e12, "tb": 1e12, "tib": 2**40}


def size(name: str, text: Any) -> int:
    """``"8GiB"``, ``"500M"``, ``"2e9"`` (bytes) as bytes: at least 1, below 8 EiB."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)\s*", str(text)) \
        if isinstance(text, str) and len(text) < 100 else None
    if not m or m.group(2).lower() not in _UNITS:
        raise _fail(name, "must be a size such as 8GiB, 500MB or 2e9", text)
    value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not math.isfinite(value) or value >= 2**63:
        raise _fail(name, "must be a finite size below 8 EiB", text)
    if value < 1:
        raise _fail(name, "must be at least 1 byte", text)
    return int(value)


def distinct(name: str, values: Sequence[Any], *, key: Any = None, got: Any = None) -> list[Any]:
    """``values`` as a list, refused when two of them are the same (compared by ``key(value)`` if given);
    the message quotes ``got`` (what the user wrote), by default the values."""
    seen: dict[Any, Any] = {}
    for v in values:
        k = v if key is None else key(v)
        if k in seen:
            same = "" if shown(seen[k]) == shown(v) else f" ({shown(seen[k])} and {shown(v)} are the same)"
            raise _fail(name, f"lists {shown(v)} more than once{same}; give each once",
                        list(values) if got is None else got)
        seen[k] = v
    return list(values)


def items(name: str, value: Any, *, key: Any = None) -> list[str]:
    """A comma-separated list (``"kl,rkl"``, or a sequence of strings) as its stripped items: not empty, no
    empty item (``"kl,,rkl"``, a trailing comma), no item twice (compared by ``key(item)``, default the
    lower-cased item)."""
    if isinstance(value, str):
        parts = [p.strip() for p in value.split(",")]
    elif isinstance(value, Sequence) and all(isinstance(v, str) for v in value):
        parts = [v.strip() for v in value]
    else:
        raise _fail(name, "must be a comma-separated list", value)
    if not parts or any(not p for p in parts):
        raise _fail(name, "must be a comma-separated list without empty items", value)
    return distinct(name, parts, key=key or str.lower, got=value)


def refield(name: str, error: FdivError) -> FdivError:
    """``error`` (``FIELD: what is wrong (got VALUE)``) with its field replaced by ``name``: a library's
    field name as the option the user typed (``algo`` in a lookup, ``--algos`` on the command line)."""
    text = str(error)
    return type(error)(f"{name}: {text.split(': ', 1)[1] if ': ' in text else text}")


class DuplicateKeyError(FdivError):
    """A JSON object with a key given twice (Python's ``json`` would keep the last value silently)."""


def _unique_pairs(name: str) -> Any:
    def hook(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in pairs:
            if k in out:
                raise DuplicateKeyError(f"{name}: gives the key {shown(k)} twice in one object; each key once "
                                        f"(got {shown(k)})")
            out[k] = v
        return out
    return hook


def json_text(text: str | bytes, name: str, **kwargs: Any) -> Any:
    """``json.loads(text, **kwargs)`` that refuses a key given twice in one object (:class:`DuplicateKeyError`,
    an :class:`FdivError` naming ``name``: the file or field).  Other errors are ``json``'s own."""
    return json.loads(text, object_pairs_hook=_unique_pairs(name), **kwargs)

