"""Atomic file writes: a killed process never leaves a half-written file in place of a good one.

Everything is first written to a temporary file in the destination's folder,
flushed to disk, then renamed over the destination (``os.replace`` is atomic on
POSIX and Windows within one file system), and the folder is flushed so that the
rename survives a crash of the machine too. A process killed mid-write leaves the
previous file intact and, at worst, a hidden ``.<name>.*.tmp`` file beside it.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator

__all__ = ["atomic_write", "atomic_save", "write_json", "write_text", "check_output_folder"]


def _temporary_beside(path: str, suffix: str) -> tuple[int, str]:
    """A new temporary file in ``path``'s folder, with the permissions a plain ``open`` would give."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.", suffix=suffix)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes files private (0600)
    return fd, tmp


def _fsync_folder(folder: str) -> None:
    """Flush a folder's entries (the rename) to disk; a no-op where folders cannot be opened (Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def _replacing(path: str | os.PathLike, suffix: str) -> Iterator[tuple[int, str]]:
    """Yield an open descriptor and the name of a temporary file beside ``path``.

    When the block ends normally the temporary file replaces ``path``; when it raises, the
    temporary file is removed and ``path`` is left untouched.
    """
    path = os.fspath(path)
    fd, tmp = _temporary_beside(path, ".tmp" + suffix)
    try:
        yield fd, tmp
        os.replace(tmp, path)
        _fsync_folder(os.path.dirname(tmp))
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator:
    """Open a temporary file beside ``path`` for writing; on success it replaces ``path``.

    If the block raises, the temporary file is removed and ``path`` is left untouched.
    """
    with _replacing(path, "") as (fd, _), os.fdopen(fd, mode, **kwargs) as f:
        yield f
        f.flush()
        os.fsync(f.fileno())


def atomic_save(save: Callable[[str], None], path: str | os.PathLike, suffix: str = "") -> None:
    """Call ``save(tmp_path)`` for a library that writes files itself, then move it to ``path``.

    ``suffix`` is appended to the temporary name when the library insists on an extension
    (Stable-Baselines3 adds ``.zip`` to names without one).
    """
    with _replacing(path, suffix) as (fd, tmp):
        os.close(fd)
        save(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_write(path, "w", encoding="utf-8") as f:
        f.write(text)


def write_json(path: str | os.PathLike, data, **kwargs) -> None:
    """Write ``data`` as indented JSON to ``path`` atomically."""
    with atomic_write(path, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=2, **kwargs)
        f.write("\n")


def check_output_folder(path: str | os.PathLike) -> None:
    """Raise ``ValueError`` unless ``path`` is a folder that can be written, or can be created.

    Creates nothing, so a tool can check its output folder before long work and still leave
    no folder behind if it then fails.
    """
    path = os.path.abspath(os.fspath(path))
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"{path} exists and is not a folder")
    existing = path
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise ValueError(f"cannot create the folder {path}: {existing} is not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"cannot write into {existing}: permission denied")
