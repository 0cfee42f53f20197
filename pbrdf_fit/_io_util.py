"""Atomic file writing: write to a temporary file in the same folder, then rename."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "write_text_atomic", "unsafe_name_reason", "is_partial_file",
           "remove_partial_files", "folder_lock", "LOCK_NAME", "MAX_NAME"]


@contextmanager
def atomic_path(path, suffix=""):
    """Yield a temporary path next to ``path``; on success rename it over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix,
                               dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp creates 0600; give the file the permissions a plain open() would (umask)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text_atomic(path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


# ---------------------------------------------------------------------------- names and leftovers
MAX_NAME = 100
_FORBIDDEN = set('/\\{}"\x00') | {chr(c) for c in range(32)} | {"\x7f"}


def unsafe_name_reason(name) -> str | None:
    """Why ``name`` cannot be one file or folder name inside an output folder (None if it can):
    non-empty, at most :data:`MAX_NAME` characters, no path separator, brace, quote or control
    character, no leading dot or space (``..``, hidden files) and no trailing space."""
    if not isinstance(name, str) or not name:
        return "is not a non-empty string"
    if len(name) > MAX_NAME:
        return f"is {len(name)} characters long; allowed at most {MAX_NAME}"
    bad = sorted({c for c in name if c in _FORBIDDEN})
    if bad:
        return (f"contains {', '.join(repr(c) for c in bad)}; a name becomes a file name, so "
                "no / \\ { } \" or control characters")
    if name[0] in ". " or name[-1] == " ":
        return "starts with '.' or a space, or ends with a space; allowed a plain file name"
    return None


# mkstemp's names: prefix + 8 characters from this alphabet + suffix (see atomic_path)
_TMP_CHARS = set("abcdefghijklmnopqrstuvwxyz0123456789_")


def is_partial_file(path) -> bool:
    """Whether ``path`` is a temporary file of :func:`atomic_path` left by an interrupted write
    (``.NAME.XXXXXXXXSUFFIX`` next to ``NAME``)."""
    name = Path(path).name
    if not name.startswith(".") or not Path(path).is_file():
        return False
    rest = name[1:]
    for i in range(len(rest)):
        if rest[i] != ".":
            continue
        target, tail = rest[:i], rest[i + 1:]
        suffix = Path(target).suffix
        if target and tail.endswith(suffix) and len(tail) - len(suffix) == 8 \
                and set(tail[:8]) <= _TMP_CHARS:
            return True
    return False


def remove_partial_files(folder, subfolders=("scenes/*",)) -> list:
    """Delete the leftovers of interrupted atomic writes in ``folder`` and the ``subfolders``
    (glob patterns) a run writes into; returns the paths removed. Call it only while holding the
    folder's :func:`folder_lock`."""
    folder = Path(folder)
    removed = []
    if not folder.is_dir():
        return removed
    places = [folder] + [d for pattern in subfolders for d in folder.glob(pattern) if d.is_dir()]
    for p in (p for d in places for p in d.glob(".*")):
        if is_partial_file(p):
            p.unlink()
            removed.append(p)
    return removed


LOCK_NAME = ".pbrdf-fit.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextmanager
def folder_lock(folder):
    """Hold ``folder/.pbrdf-fit.lock`` (this process's pid) for the ``with`` block.

    Yields None when taken; raises :class:`FileExistsError` with the holder's pid as its
    ``pid`` attribute when a living process holds it. A lock left by a dead process (a killed run)
    is taken over."""
    folder = Path(folder)
    lock = folder / LOCK_NAME
    for _ in range(3):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(lock.read_text(encoding="ascii").strip() or "0")
            except (OSError, ValueError):
                pid = 0
            if pid > 0 and pid != os.getpid() and _alive(pid):
                err = FileExistsError(f"{lock} is held by process {pid}")
                err.pid, err.filename = pid, str(lock)
                raise err from None
            try:                                        # stale: its process is gone
                lock.unlink()
            except FileNotFoundError:
                pass
            continue
        with os.fdopen(fd, "w", encoding="ascii") as fh:
            fh.write(f"{os.getpid()}\n")
        break
    else:
        err = FileExistsError(f"{lock} could not be taken")
        err.pid, err.filename = 0, str(lock)
        raise err
    try:
        yield
    finally:
        try:
            if lock.read_text(encoding="ascii").strip() == str(os.getpid()):
                lock.unlink()
        except OSError:
            pass
