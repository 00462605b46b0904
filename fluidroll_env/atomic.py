"""Atomic file writes: a killed process never leaves a half-written file in place of a good one.

Everything is first written to a temporary file in the destination's folder,
flushed to disk, then renamed over the destination (``os.replace`` is atomic on
POSIX and Windows within one file system).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator

__all__ = ["atomic_write", "atomic_save", "write_json", "write_text"]


def _temporary_beside(path: str, suffix: str) -> tuple[int, str]:
    """A new temporary file in ``path``'s folder, with the permissions a plain ``open`` would give."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.", suffix=suffix)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes files private (0600)
    return fd, tmp


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator:
    """Open a temporary file beside ``path`` for writing; on success it replaces ``path``.

    If the block raises, the temporary file is removed and ``path`` is left untouched.
    """
    path = os.fspath(path)
    fd, tmp = _temporary_beside(path, ".tmp")
    try:
        with os.fdopen(fd, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def atomic_save(save: Callable[[str], None], path: str | os.PathLike, suffix: str = "") -> None:
    """Call ``save(tmp_path)`` for a library that writes files itself, then move it to ``path``.

    ``suffix`` is appended to the temporary name when the library insists on an extension
    (Stable-Baselines3 adds ``.zip`` to names without one).
    """
    path = os.fspath(path)
    fd, tmp = _temporary_beside(path, ".tmp" + suffix)
    os.close(fd)
    try:
        save(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_write(path, "w", encoding="utf-8") as f:
        f.write(text)


def write_json(path: str | os.PathLike, data, **kwargs) -> None:
    """Write ``data`` as indented JSON to ``path`` atomically."""
    with atomic_write(path, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=2, **kwargs)
        f.write("\n")
