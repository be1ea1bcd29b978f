"""The one writer: every file the toolkit writes leaves through here.

The contract, for every destination:

* **checked before any work**: :func:`output_file` and :func:`output_dir` refuse
  an empty path, a file path ending in a separator (``newdir/`` names a folder),
  a missing or non-folder parent, a name longer than the file
  system allows, an existing file (unless ``force``), a directory where a file is
  wanted (or a file where a folder is), and prove that the folder is writable by
  actually creating (and removing) a temporary file in it, so a path that cannot
  be written fails in well under a second, as root too (``/proc``, read-only
  mounts);
* **atomic**: the bytes go to a temporary file in the target folder, which is
  renamed into place only once complete; a failure removes it, so nothing is left
  behind (a folder :func:`output_dir` created for the purpose is removed again if
  nothing was written into it);
* **never replacing** a user's file unless ``force``: without it the temporary
  file is *linked* to its name, which fails if a file of that name appeared
  meanwhile;
* **the user's umask**: files are created as ``open(..., "w")`` would create them
  (``0o666 & ~umask``, typically ``0644``), not ``mkstemp``'s ``0600``.

Every refusal is a :class:`~tabular_fdiv.errors.FdivError` naming the field,
``FIELD: what is wrong (got PATH)``.
"""

from __future__ import annotations

import errno
import json
import os
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field as _field
from pathlib import Path
from typing import IO, Any

from .errors import FdivError

__all__ = ["Destination", "DirDestination", "output_file", "output_dir", "file_mode", "write_json_doc"]

_PREFIX = ".fdiv-"


def file_mode() -> int:
    """The mode a new file gets under the current umask (``0o666 & ~umask``)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def _shown(path: Any) -> str:
    text = str(path)
    return repr(text if len(text) <= 120 else text[:117] + "...")


def _reason(e: OSError) -> str:
    return e.strerror or type(e).__name__


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def _probe(folder: Path, name: str, what: str) -> None:
    """Create and remove a temporary file in ``folder``: the proof that it can be written."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=_PREFIX + "probe-")
    except OSError as e:
        raise FdivError(f"{name}: cannot write in the folder {str(folder)!r}: {_reason(e)} (got {what})") from None
    os.close(fd)
    try:
        os.unlink(tmp)
    except OSError:  # pragma: no cover - we just made it
        pass


def _as_path(path: Any, name: str) -> Path:
    if path is None or not isinstance(path, (str, os.PathLike)):
        raise FdivError(f"{name}: must name a file or folder (got {path!r})")
    text = os.fspath(path)
    if isinstance(text, bytes) or not text.strip():
        raise FdivError(f"{name}: must not be empty (got {text!r})")
    if "\x00" in text:
        raise FdivError(f"{name}: must not contain a NUL character (got {text!r})")
    return Path(text)


def _check_name(path: Path, name: str) -> None:
    limit = _name_max(path.parent if path.parent.is_dir() else Path("."))
    if len(os.fsencode(path.name)) > limit:
        raise FdivError(f"{name}: the file name is longer than the {limit} bytes the file system allows "
                        f"(got {_shown(path)})")


@dataclass(frozen=True)
class Destination:
    """A checked output file: write it once, atomically, with :meth:`write_bytes`, :meth:`write_text`,
    :meth:`write_json` or, for writers that need a file name (``savefig``, ``np.savez``, ``torch.save``),
    :meth:`staged`."""

    path: Path
    field: str = "out"
    force: bool = False
    on_commit: Callable[[], object] | None = None  # called after the rename; its value is ignored

    @contextmanager
    def staged(self, suffix: str = "") -> Iterator[Path]:
        """A temporary path in the target folder; renamed onto :attr:`path` when the block ends without error.

        The folder is made first if this destination lies in an :class:`DirDestination` still to be created.
        """
        if self.on_commit is not None:
            self.on_commit()
        folder = self.path.parent
        try:
            fd, tmp = tempfile.mkstemp(dir=folder, prefix=_PREFIX, suffix=suffix or self.path.suffix)
        except OSError as e:
            raise FdivError(f"{self.field}: cannot write in the folder {str(folder)!r}: {_reason(e)} "
                            f"(got {_shown(self.path)})") from None
        os.close(fd)
        try:
            yield Path(tmp)
            os.chmod(tmp, file_mode())
            self._commit(tmp)
        finally:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass

    @contextmanager
    def open(self, mode: str = "w") -> Iterator[IO[Any]]:
        """The temporary file opened for writing (``"w"`` text, ``"wb"`` bytes); committed on success."""
        if mode not in ("w", "wb"):
            raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
        with self.staged() as tmp, (open(tmp, "w", encoding="utf-8") if mode == "w" else open(tmp, "wb")) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())

    def write_bytes(self, data: bytes) -> Path:
        with self.open("wb") as fh:
            fh.write(data)
        return self.path

    def write_text(self, text: str) -> Path:
        with self.open("w") as fh:
            fh.write(text)
        return self.path

    def write_json(self, doc: Any, *, indent: int | None = 1) -> Path:
        """``doc`` as JSON (``allow_nan=False``: infinities must already be strings), one newline at the end."""
        return self.write_text(json.dumps(doc, indent=indent, allow_nan=False) + "\n")

    def _commit(self, tmp: str) -> None:
        if self.force:
            if self.path.is_dir():
                raise FdivError(f"{self.field}: is a directory (got {_shown(self.path)})")
            os.replace(tmp, self.path)
            return
        try:
            os.link(tmp, self.path)  # fails if the name exists, whatever appeared meanwhile
        except FileExistsError:
            raise FdivError(f"{self.field}: exists; choose a new name or pass --force to replace it "
                            f"(got {_shown(self.path)})") from None
        except OSError as e:
            if e.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
                raise FdivError(f"{self.field}: cannot be written: {_reason(e)} (got {_shown(self.path)})") from None
            if os.path.lexists(self.path):  # no hard links here: check, then rename
                raise FdivError(f"{self.field}: exists; choose a new name or pass --force to replace it "
                                f"(got {_shown(self.path)})") from None
            os.replace(tmp, self.path)


def output_file(path: Any, name: str = "out", *, force: bool = False, suffix: str | None = None) -> Destination:
    """A file the command will write, checked now (see the module docstring).

    Args:
        path: the file.
        name: the field the messages name (``out``, ``npz``).
        force: replace an existing regular file.
        suffix: the ending the name must have (``.npz``), or ``None``.
    """
    p = _as_path(path, name)
    text = os.fspath(path)
    if text.endswith(os.sep) or (os.altsep and text.endswith(os.altsep)):
        # Path() drops a trailing separator: "newdir/" names a folder, never the file "newdir"
        raise FdivError(f"{name}: ends in a separator, so it names a folder; name a file (got {_shown(text)})")
    if os.path.basename(text) in (".", ".."):
        raise FdivError(f"{name}: must name a file, not a folder (got {_shown(text)})")
    if suffix is not None and p.suffix != suffix:
        raise FdivError(f"{name}: the file name must end in {suffix} (got {_shown(p)})")
    if p.name in ("", ".", ".."):
        raise FdivError(f"{name}: must name a file, not a folder (got {_shown(p)})")
    parent = p.parent
    if not parent.exists():
        raise FdivError(f"{name}: the folder {str(parent)!r} does not exist (got {_shown(p)})")
    if not parent.is_dir():
        raise FdivError(f"{name}: {str(parent)!r} is not a folder, so the file cannot be written (got {_shown(p)})")
    _check_name(p, name)
    if os.path.lexists(p):
        st = os.stat(p) if p.exists() else os.lstat(p)
        if stat.S_ISDIR(st.st_mode):
            raise FdivError(f"{name}: is a directory; name a file (got {_shown(p)})")
        if not stat.S_ISREG(st.st_mode):
            raise FdivError(f"{name}: exists and is not a regular file (got {_shown(p)})")
        if not force:
            raise FdivError(f"{name}: exists; choose a new name or pass --force to replace it (got {_shown(p)})")
    _probe(parent, name, _shown(p))
    return Destination(p, name, bool(force))


@dataclass
class DirDestination:
    """A checked output folder: :meth:`file` gives a checked :class:`Destination` inside it.

    The folder (and missing parents) is created when the first file is committed, so a run that fails
    before writing leaves nothing behind.
    """

    path: Path
    field: str = "out"
    force: bool = False
    _made: list[Path] = _field(default_factory=list)

    def ensure(self) -> Path:
        """Create the folder (and missing parents) now."""
        if not self.path.is_dir():
            missing = [a for a in [self.path, *self.path.parents] if not a.exists()]
            try:
                self.path.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise FdivError(f"{self.field}: cannot create the folder: {_reason(e)} (got {_shown(self.path)})"
                                ) from None
            self._made.extend(reversed(missing))
        return self.path

    def file(self, name: str) -> Destination:
        """The file ``name`` in the folder (refused if it exists, unless ``force``)."""
        p = self.path / name
        if os.path.lexists(p):
            if p.is_dir() or not p.is_file():
                raise FdivError(f"{self.field}: {str(p)!r} exists and is not a regular file (got {_shown(self.path)})")
            if not self.force:
                raise FdivError(f"{self.field}: {str(p)!r} exists; choose another folder or pass --force to "
                                f"replace it (got {_shown(self.path)})")
        return Destination(p, self.field, self.force, on_commit=self.ensure)

    def discard_if_empty(self) -> None:
        """Remove the folders this destination created if nothing was written into them."""
        for d in reversed(self._made):
            try:
                d.rmdir()
            except OSError:
                break
        self._made.clear()


def output_dir(path: Any, name: str = "out", *, force: bool = False, files: Iterable[str] = ()) -> DirDestination:
    """A folder the command will write files into, checked now.

    Args:
        path: the folder (created, with missing parents, when the first file is written).
        name: the field the messages name.
        force: replace files of the same names already there.
        files: the names the command will write, if known: any that exists is refused now (unless
            ``force``), not after the work.
    """
    p = _as_path(path, name)
    if os.path.lexists(p) and not p.is_dir():
        raise FdivError(f"{name}: exists and is not a folder; name a folder (got {_shown(p)})")
    existing = next((a for a in [p, *p.parents] if os.path.lexists(a)), Path("."))
    if not existing.is_dir():
        raise FdivError(f"{name}: {str(existing)!r} is not a folder, so {str(p)!r} cannot be created (got {_shown(p)})")
    for part in p.parts:
        if len(os.fsencode(part)) > _name_max(existing):
            raise FdivError(f"{name}: a folder name is longer than the file system allows (got {_shown(p)})")
    _probe(existing, name, _shown(p))
    out = DirDestination(p, name, bool(force))
    for f in files:
        out.file(f)
    return out


def write_json_doc(doc: Any, path: Any, name: str = "out", *, force: bool = False, indent: int | None = 1) -> Path:
    """Check ``path`` and write ``doc`` there as JSON (for callers that have the document already)."""
    return output_file(path, name, force=force).write_json(doc, indent=indent)
