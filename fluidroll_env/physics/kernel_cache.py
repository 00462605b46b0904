"""Keep numba's on-disk cache of the compiled kernels in step with their sources.

numba checks a cached function against the source file that defines it, but not
against the files of the functions it inlines, nor the module constants it freezes:
after an edit of ``physics/dynamics.py`` the kernels of ``integrate.py`` and
``simulator.py`` would load stale machine code from ``__pycache__``. `refresh` keeps a
hash of every kernel source beside the cache and empties the cache when
the hash changes.
"""

from __future__ import annotations

import contextlib
import glob
import hashlib
import os

KERNEL_SOURCES = ("kernel_parameters.py", "terrain.py", "dynamics.py", "rod.py", "integrate.py", "simulator.py",
                  "observation.py", "hardware.py", "sensors.py", "motor.py", "hardware_state.py",
                  "diagnostics.py", "level.py")
"""The files that define compiled kernels or the constants they read, in this folder."""
STAMP_NAME = "kernels.sha256"


def sources_hash(package_dir: str) -> str:
    """SHA-256 of the kernel sources' contents."""
    digest = hashlib.sha256()
    for name in KERNEL_SOURCES:
        with open(os.path.join(package_dir, name), "rb") as f:
            digest.update(name.encode() + b"\0" + f.read())
    return digest.hexdigest()


def refresh(package_dir: str | None = None) -> bool:
    """Empty the kernel cache of ``package_dir`` (default: this folder) if the sources changed; True if it did."""
    package_dir = package_dir or os.path.dirname(os.path.abspath(__file__))
    cache_dir = os.path.join(package_dir, "__pycache__")
    stamp_path = os.path.join(cache_dir, STAMP_NAME)
    try:
        current = sources_hash(package_dir)
    except OSError:
        return False
    try:
        with open(stamp_path, encoding="ascii") as f:
            if f.read().strip() == current:
                return False
    except OSError:
        pass
    with contextlib.suppress(OSError):
        os.makedirs(cache_dir, exist_ok=True)
        for path in glob.glob(os.path.join(glob.escape(cache_dir), "*.nb[ci]")):
            with contextlib.suppress(OSError):
                os.remove(path)
        tmp = f"{stamp_path}.{os.getpid()}.tmp"
        with open(tmp, "w", encoding="ascii") as f:
            f.write(current + "\n")
        os.replace(tmp, stamp_path)
    return True
